"""Capture: real facial motion (optical marker data) made into FAP sequences.

Readers (:mod:`facecast.capture.readers`) turn C3D, TRC and CSV marker files into one
:class:`~facecast.capture.markers.MarkerData`; a marker map
(:mod:`facecast.capture.marker_map`) says which marker sits on which MPEG-4 feature point and
which are rigid (stabilisation) markers; :mod:`facecast.capture.solve` stabilises, finds the
neutral frame, fills short gaps and measures the FAPs. docs/capture.md describes the steps.
"""
