"""Browser visualisation with meshcat: live while a run flies, replayed afterwards, exported to HTML.

Modules (import them directly; this package imports nothing heavy, and no
simulation module imports meshcat, so a run without a viewer pays nothing):

- :mod:`.scene`: a MuJoCo model's visible geoms as meshcat objects, one node
  per body, moved by ``data.xpos`` / ``data.xquat``;
- :mod:`.overlays`: 3-sigma track ellipsoids, fitted shapes, sensor rays and
  FOV frusta, zone spheres, planned/flown lines, the colour legend, camera;
- :mod:`.record`: the recorded-run format (``Recording``, ``.npz``) and the
  ``Recorder`` runner hook;
- :mod:`.replay`: a recording as a scrubbable meshcat animation and its
  self-contained HTML export (:func:`.replay.export_html`);
- :mod:`.live`: ``LiveViewer``, the live runner hook (30 Hz of sim time);
- :mod:`.server`: a meshcat server bound to 127.0.0.1 only;
- :mod:`.static`: the offline HTML page builder (meshcat's bundle inlined);
- :mod:`.encounter_view`: the closed loop (uavsim.encounter.closed_loop) seen by the viewer;
- :mod:`.demo`: a flight to watch (runner + world, no sensing);
- :mod:`.cli`: ``uavsim view``.
"""
