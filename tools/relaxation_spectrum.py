"""How well the fictitious masses condition the dynamic relaxation, from the real tangent.

    python tools/relaxation_spectrum.py [--increment 7] [--set KEY=VALUE ...]

Runs scenes/single_bubble.yaml to the given converged increment, forms the tangent
stiffness of the whole model there by central differences of the residual (one column
per free dof: ~4,600 residual evaluations, ~30 s at the default mesh), and compares it
with the masses the solver would use (the stiffness bound plus the contact share of
the nodes in contact):

- per layer, the median ratio of the bound to the assembled absolute row sums (1 would
  be exact; the Gershgorin guarantee needs >= 1 at the nodes that limit the step);
- the largest eigenvalues of M^-1 K (the unit step is stable below 4) and where their
  modes live, and the lowest ones (the slow modes the relaxation has to remove). With
  coarse modes (`solver.coarse_spacing`) it is the augmented system [I Phi]^T K [I Phi]
  with the fine and coarse masses (its zero eigenvalues, the redundancy of the two sets
  of coordinates, dropped), and where a mode lives is measured by its displacements.

docs/performance_tried.md quotes its figures.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--increment", type=int, default=7)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="scene override, repeatable")
    args = ap.parse_args(argv)

    from slow_mode import converged_run
    from tisim.kernels import relaxation as R
    from tisim.kernels import params as P
    from tisim.mesh.fingertip import LAYER_NAMES
    from tisim.solver import evaluate

    scene, m, dev, run = converged_run(args.set, args.increment + 1)
    u0 = dev.get("node_u")
    relax = run.relax
    relax.update_masses()
    bound = dev.get("node_stiffness")
    evaluate(dev)  # contact stiffness of the converged state: the share the step kernel adds
    contact_k = dev.get("node_contact_k")
    inv_mass = dev.get("node_inv_mass").copy()
    free = inv_mass > 0
    share = scene.solver.mass_safety / 4.0 * contact_k
    inv_mass[free] = 1.0 / (1.0 / inv_mass[free] + np.repeat(share[:, None], 2, axis=1)[free])

    idx = np.flatnonzero(free.reshape(-1))
    eps = 1e-9
    tangent = np.zeros((len(idx), len(idx)))
    for c, i in enumerate(idx):
        cols = []
        for sign in (1.0, -1.0):
            u = u0.reshape(-1).copy()
            u[i] += sign * eps
            dev.put("node_u", u.reshape(-1, 2))
            evaluate(dev)
            cols.append(dev.get("node_r").reshape(-1)[idx])
        tangent[:, c] = -(cols[0] - cols[1]) / (2 * eps)
    asym = np.linalg.norm(tangent - tangent.T) / np.linalg.norm(tangent)
    tangent = 0.5 * (tangent + tangent.T)
    print(f"increment {args.increment}: {len(idx)} free dofs, tangent asymmetry {asym:.2e} (symmetrised)")

    node = idx // 2
    rows = np.zeros(2 * m.n_nodes)
    rows[idx] = np.abs(tangent).sum(axis=1)
    rows = rows.reshape(-1, 2).max(axis=1)
    layer = np.full(m.n_nodes, -1)
    for e, nodes in enumerate(m.elem_nodes):
        layer[nodes] = np.maximum(layer[nodes], m.elem_layer[e])
    print("bound / assembled absolute row sums (median per layer; contact excluded from both where apart):")
    for lay in sorted(set(layer)):
        sel = (layer == lay) & (rows > 0) & (contact_k == 0)
        name = LAYER_NAMES[lay] if lay >= 0 else "membranes"
        print(f"  {name:14s} {np.median(bound[sel] / rows[sel]):5.2f}  ({sel.sum()} nodes)")

    s = np.sqrt(inv_mass.reshape(-1)[idx])
    system = tangent
    if relax.coarse is not None:
        # the augmented system of the coarse modes: [I Phi]^T K [I Phi] with their masses and contact share
        phi_all = relax.coarse.phi
        state = dev.get("mode_state")
        mode_mass = 1.0 / state[:, R.MODE_INV_MASS] + dev.fparams[P.F_CONTACT_MASS] * (
            np.abs(phi_all).T @ np.repeat(contact_k, 2)
        )
        inv_mass_fine = dev.get("node_inv_mass").copy()
        share = dev.fparams[P.F_CONTACT_MASS] * contact_k
        inv_mass_fine[free] = 1.0 / (1.0 / inv_mass_fine[free] + np.repeat(share[:, None], 2, axis=1)[free])
        phi = phi_all[idx]
        k_phi = tangent @ phi
        system = np.block([[tangent, k_phi], [k_phi.T, phi.T @ k_phi]])
        s = np.sqrt(np.concatenate([inv_mass_fine.reshape(-1)[idx], 1.0 / mode_mass]))
        print(f"with {phi.shape[1]} coarse modes: the augmented system (zero eigenvalues of its redundancy dropped)")
    lam, vec = np.linalg.eigh(s[:, None] * system * s[None, :])
    if relax.coarse is not None:
        keep = np.abs(lam) > 1e-9 * lam[-1]
        lam, vec = (
            lam[keep],
            vec[: len(idx), keep] * s[: len(idx), None] + phi @ (vec[len(idx) :, keep] * s[len(idx) :, None]),
        )
        vec /= np.linalg.norm(vec, axis=0)  # as displacements
    print(f"lambda(M^-1 K): largest {lam[-1]:.3f} (stable below 4), lowest {', '.join(f'{x:.3g}' for x in lam[:5])}")
    for k in (-1, 0, 1):
        w = vec[:, k] ** 2
        share_by_layer = {}
        for lay in sorted(set(layer)):
            name = LAYER_NAMES[lay] if lay >= 0 else "membranes"
            share_by_layer[name] = w[layer[node] == lay].sum()
        top = max(share_by_layer, key=share_by_layer.get)
        print(f"  mode {lam[k]:.3g}: {share_by_layer[top]:.0%} in {top}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
