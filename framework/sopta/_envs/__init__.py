"""The Gymnasium adapters behind the public :mod:`sopta.envs`: any world as an env (``world``),
the options as an SMDP env (``options``), and their ``rgb_array`` frames (``frames``)."""
