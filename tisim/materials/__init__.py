"""Constitutive laws of the solid elements, one module per law, listed in LAWS.

A law module holds everything about the law: its scene block (the dataclass `Params`, with
`row()`, `problem()`, `shear_modulus`, `bulk`, `plane_strain_modulus` and `density`), its NumPy twin (`stress`,
`scale_shear`, `wave_modulus`) and its Taichi function (`kernel()`, built on first use, so that
the scene and the model never import Taichi). `SPLIT` says whether the law is isochoric at the
Gauss points with the element's mean-dilatation volumetric part K/2 (Jbar - 1)^2, K = row[2].
A law's id (`Model.material_model`, `kernels.solid`) is its index in LAWS: adding a law is one
module and one entry here.
"""

from __future__ import annotations

from typing import Union

from . import linear_elastic, mooney_rivlin, ogden

LAWS = (mooney_rivlin, linear_elastic, ogden)

MooneyRivlin = mooney_rivlin.MooneyRivlin
LinearElastic = linear_elastic.LinearElastic
Ogden = ogden.Ogden

MATERIAL_MODELS = {law.NAME: law.Params for law in LAWS}  # the scene's `model:` key -> block
Material = Union[tuple(law.Params for law in LAWS)]


def law_id(mat) -> int:
    """The id of a material block's law (its index in LAWS)."""
    for i, law in enumerate(LAWS):
        if isinstance(mat, law.Params):
            return i
    raise TypeError(f"not a material block: {mat!r}")
