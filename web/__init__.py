"""What users see of a result outside the solver: the playback page (later) and the exports.

Everything here is a pure function of a result dict (the JSON written by ``runpredict solve``,
:meth:`solver.solve.Solution.to_dict`); nothing starts a server at import time.
"""
