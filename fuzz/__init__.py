"""Coverage-guided fuzzing of facecast's readers with atheris (libFuzzer for Python).

    python -m fuzz --list                       # the targets
    python -m fuzz fap --seconds 60             # one target for a minute
    python -m fuzz all --seconds 5              # every target in turn (one process each)

Targets are in ``fuzz.targets``, generated seeds in ``fuzz.seeds``; the real files of
../shared/data/ are read in place as further seed corpora. docs/reliability.md has the figures.
"""
