"""runpredict's numerics: skeleton, dynamics, B-splines, gait timing, transcription and solve.

``FORMULATION`` names the version of the optimal-control transcription; change it whenever a change to
``solver/`` can change a result for the same request (stored results are reused only for the same one).
"""
FORMULATION = "2026-12-22.4"
