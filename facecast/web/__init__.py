"""The browser player: the adaptation server's application with a page that plays its items
adapted to a device profile (glTF with three.js, or animated SVG), composed from the server
(adaptation), the glTF export (interop) and the SVG (player). See docs/web-player.md."""
