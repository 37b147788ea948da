"""Named records handed to the compiled time loop (:func:`scatter.fdtd.driver.advance`).

Numba compiles named tuples as records whose fields are read by name, so a field reordered here
cannot silently feed another one in the kernels. Built by :class:`scatter.fdtd.Simulation`.
"""

from __future__ import annotations

from collections import namedtuple

__all__ = ["SourceArgs", "IncidentArgs", "MotionArgs", "PmlArgs", "DftArgs", "FrameArgs", "CylinderArgs", "FocusArgs"]

#: The Gaussian source: ``active``, its patch's first row ``j0`` and column ``i0``, ``patch``
#: (rows, cols) weights, ``gain`` (the step's source scale), angular frequency ``omega`` (rad/s)
#: and ``ramp_time`` (s) of the ramped tone; or, with ``pulse``, the Gaussian pulse's envelope
#: centre ``delay`` and width ``duration`` (s).
SourceArgs = namedtuple("SourceArgs", "active j0 i0 patch gain omega ramp_time pulse delay duration")
#: The incident field's frames over Omega (F, no, no), its ``n_transient`` steps before the
#: periodic part of ``period`` steps, and ``active``.
IncidentArgs = namedtuple("IncidentArgs", "frames n_transient period active")
#: The robot's linear motion during a call: centres ``c0`` (M, 2) m and radii ``r0`` (M,) at time
#: ``t0`` s, velocities ``u`` (M, 2) m/s and radius rates ``rdot`` (M,) m/s, the band ``reach`` (M,)
#: m rebuilt around each outline, ``faces`` (M,) whether faces are rebuilt, ``parallel`` band
#: rebuilds, and ``moving``.
MotionArgs = namedtuple("MotionArgs", "c0 r0 u rdot t0 reach faces parallel moving")
#: PML factors at the cell centres and the faces (:func:`scatter.fdtd.pml.pml_factors`).
PmlArgs = namedtuple("PmlArgs", "a_centres f_centres a_faces f_faces")
#: The steady-state DFT accumulators (N, N) float64 and whether to accumulate.
DftArgs = namedtuple("DftArgs", "re im active")
#: Storage (n, no, no) float32 for Omega's pressure after each step and whether to store.
FrameArgs = namedtuple("FrameArgs", "array active")
#: Every cylinder's centre ``cx``, ``cy`` (M,) m, radius ``r`` (M,) m, kind code ``kind`` (M,)
#: (:data:`scatter.fdtd.materials.KIND_CODES`), interior ``stiffness`` and ``density`` (M,).
CylinderArgs = namedtuple("CylinderArgs", "cx cy r kind stiffness density")
#: The focus rectangle over Omega's cells: per-column weights ``fx`` (n_omega,) and per-row weights
#: ``fy`` (n_omega,) in [0, 1] (the fraction of each cell's width / height inside it), nonzero only
#: for columns ``i0 <= i < i1`` and rows ``j0 <= j < j1`` (indices into Omega) and 1 strictly inside.
FocusArgs = namedtuple("FocusArgs", "fx fy i0 i1 j0 j1")
