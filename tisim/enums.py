"""Integer ids shared by the NumPy side (scene, mesh, model, result) and the Taichi kernels.

This module imports nothing, so that model building, results and figures never import Taichi;
the kernels read the same values as compile-time constants. (Material law ids are the
indices of `tisim.materials.LAWS`.)
"""

# Node groups: which boundary condition moves a node (`model.Model.node_group`)
GROUP_FREE, GROUP_BONE, GROUP_SUPPORT, GROUP_SYMMETRY = 0, 1, 2, 3

# Contact: the surfaces a slave node may touch (bit flags) and what it penetrates (kinds)
FLAG_PLATE, FLAG_WALL, FLAG_PROBE, FLAG_SKIN, FLAG_MEMBRANE = 1, 2, 4, 8, 16
KIND_PLATE, KIND_WALL, KIND_PROBE, KIND_SKIN, KIND_MEMBRANE = 0, 1, 2, 3, 4
N_KINDS = 5

# Gas cells: how a cell's pressure follows its area (group_params row [mode, p_ref, A_ref, dp])
GAS_PRESCRIBED = 0
GAS_ISENTROPIC = 1

# Bending hinges at a symmetry plane: which end is mirrored
MIRROR_NONE, MIRROR_FIRST, MIRROR_LAST = 0, 1, 2

# Viscous (Prony) history update of the solids: off, advance one step, initialise
VISCO_OFF, VISCO_STEP, VISCO_INIT = 0, 1, 2
