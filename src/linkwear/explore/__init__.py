"""``linkwear explore``: a local web app (a Bokeh server) to change a design's lengths and watch it live.

:mod:`.model` turns a design into plain arrays (no web framework); :mod:`.results` reads a study's front from a
results folder (CSV and JSON only); :mod:`.app` builds the Bokeh document; :mod:`.server` serves it on
127.0.0.1. The physics is :func:`linkwear.evaluate` on its dense path (no compile before the first result) and
:func:`linkwear.evaluate_walker.evaluate_walker` for a walker.
"""
