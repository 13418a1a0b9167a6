"""The step kernel's variant (`kernels.variant`) follows the parameter arrays: each bit is set
exactly when the parameters need its code, and combinations no variant covers are refused."""

import numpy as np
import pytest

from tisim.kernels import launch as L

from tisim.kernels import params as P
from tisim.kernels import variant as V


def _params(**kw):
    fparams, iparams = np.zeros(P.N_FPARAMS), np.zeros(P.N_IPARAMS, np.int32)
    iparams[P.I_DAMPING] = P.DAMP_ADAPTIVE
    iparams[P.I_MODES] = 12
    for key, value in kw.items():
        if key in P.FLOAT_SLOTS:
            fparams[P.FLOAT_SLOTS[key]] = value
        else:
            iparams[P.INT_SLOTS[key]] = value
    return fparams, iparams


def test_the_relaxation_without_friction_or_probe_is_the_plain_variant():
    assert L.step_variant(*_params()) == 0


@pytest.mark.parametrize(
    "kw, bits",
    [
        ({"MU": 0.3}, V.FRICTION),
        ({"PROBE_R": 2e-3}, V.PROBE),  # a probe in the scene, not yet pressed
        ({"PROBE": 1, "PROBE_R": 2e-3, "MU": 0.1}, V.PROBE | V.FRICTION),
        ({"DYNAMIC": 1, "MODES": 0, "DAMPING": P.DAMP_FIXED, "BETA": 1e-5}, V.DYNAMIC),
    ],
)
def test_each_bit_follows_its_parameter(kw, bits):
    assert L.step_variant(*_params(**kw)) == bits
    assert L.step_variant(*_params(**kw), viscous="DYNAMIC" in kw) == bits | (V.VISCOUS if "DYNAMIC" in kw else 0)


@pytest.mark.parametrize(
    "kw, viscous, match",
    [
        ({"DYNAMIC": 1, "DAMPING": P.DAMP_FIXED}, False, "without coarse modes"),  # modes still on
        ({"DYNAMIC": 1, "MODES": 0}, False, "adaptive damping"),
        ({"BETA": 1e-5}, False, "need DYNAMIC"),
        ({"BONE_RIGID": 1}, False, "need DYNAMIC"),
        ({}, True, "need DYNAMIC"),
    ],
)
def test_combinations_no_variant_covers_are_refused(kw, viscous, match):
    with pytest.raises(RuntimeError, match=match):
        L.step_variant(*_params(**kw), viscous=viscous)
