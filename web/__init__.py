"""The dashboard page (index.html, app.js, style.css, vendored uPlot): package data, served by server.app."""
