"""`render-anim view OUTDIR`: a local web page to look at a render job or a golden-check report
(renderfarm.viewer.server; the page itself is the static files in static/)."""
