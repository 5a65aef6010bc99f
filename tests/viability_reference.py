"""A brute-force viability kernel with the scipy reference stride, written apart from
:mod:`slipcas.analysis.viability` (plain loops over cells, no shared code): the peer the
tests and ``benchmarks/analysis.py`` compare the batched CasADi kernel with.

Setting of vibly's SLIP demo: state = apex height at a fixed energy, action = touchdown
angle; a cell fails when the scipy stride raises (fall, no liftoff, ...) or its next apex
has a non-positive forward speed. A state-action pair stays viable while its next height
lands between two grid heights that are both viable (outside the grid: the outermost
grid height must be viable); a state is viable while some action is.
"""
from __future__ import annotations

import math

import numpy as np

from slipcas.errors import StepError
from slipcas.maps.reference import reference_stride


def vibly_slip_setting():
    """vibly's SLIP demo: m = 80 kg, rho0 = 1 m, k = 8200 N/m, g = 9.81 m/s^2, no damping;
    energy of the apex (z = 0.85 m, ydot = 5.5 m/s); states = normalised heights
    ``s = m g z / E`` on ``linspace(0.1, 1, 181)`` without the last (s = 1: no speed),
    actions = angles of attack ``linspace(-10, 70, 161)`` deg (ours: ``theta_td = -aoa``)."""
    m, g = 80.0, 9.81
    E = m * 5.5**2 / 2 + m * g * 0.85
    s = np.linspace(0.1, 1.0, 181)[:-1]
    z = s * E / (m * g)
    theta = np.sort(-np.radians(np.linspace(-10.0, 70.0, 161)))
    return dict(m=m, rho0=1.0, g=g, k=8200.0, d=0.0, energy=E, z_grid=z, theta_grid=theta)


def brute_force_cells(model, z_grid, theta_grid, k, energy, rtol=1e-10, atol=1e-10, cells=None):
    """Next apex height of every cell (NaN: failed), by scipy, cell by cell."""
    N, M = len(z_grid), len(theta_grid)
    z_next = np.full((N, M), np.nan)
    todo = [(i, j) for i in range(N) for j in range(M)] if cells is None else cells
    for i, j in todo:
        z = float(z_grid[i])
        ke = 2.0 * (energy / model.m - model.g * z)
        if ke <= 0:
            continue
        X = [z, math.sqrt(ke)]
        u = [float(theta_grid[j]), model.rho0, model.rho0]
        try:
            Xn = reference_stride(model, X, u, [k, 0.0], rtol=rtol, atol=atol).X_next
        except StepError:
            continue
        if Xn[1] > 0:
            z_next[i, j] = Xn[0]
    return z_next


def brute_force_kernel(z_grid, z_next):
    """Viable cells (N, M) and states (N,) by plain loops until nothing changes."""
    N, M = z_next.shape
    viable = [[not math.isnan(z_next[i][j]) for j in range(M)] for i in range(N)]
    states = [any(row) for row in viable]
    changed = True
    while changed:
        changed = False
        for i in range(N):
            for j in range(M):
                if not viable[i][j]:
                    continue
                zn = z_next[i][j]
                above = next((b for b in range(N) if z_grid[b] > zn), N)  # first grid height above
                neighbours = [b for b in (above - 1, above) if 0 <= b < N]
                if not all(states[b] for b in neighbours):
                    viable[i][j] = False
        new = [any(row) for row in viable]
        if new != states:
            states, changed = new, True
    return np.array(viable, dtype=bool), np.array(states, dtype=bool)
