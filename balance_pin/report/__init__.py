"""The thesis reproduction report (``balance-pin reproduce``).

Modules, one job each:

- :mod:`.scenarios` -- the chapter-5 scenario table, each row a thesis claim;
- :mod:`.tables` -- the printed linear tables (5.4, 5.8) and the computed ones;
- :mod:`.reproduce` -- runs every scenario on every model and judges the claims;
- :mod:`.sensitivity` -- the ±10 % one-at-a-time parameter study;
- :mod:`.figures` -- PNG figures (state and floor forces vs time, tornado plot);
- :mod:`.writer` -- report.md and report.html from one document model.

Angles are the thesis's ABSOLUTE angles (θ1 legs, θ2 upper body, from the upward
vertical, rad) everywhere in this package; SI units throughout.
"""
