"""tools/kernel_asm.py: the instruction counts it reports, on hand-written llc-style input."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))

import kernel_asm  # noqa: E402

# llc's layout: an inner loop whose latch block comes before its header, a block of the
# outer loop after the inner one, and one instruction outside every loop
ASM = """\
f:
\tmovl\t$0, %eax
.LBB0_1:                                # %outer
                                        # =>This Loop Header: Depth=1
                                        #     Child Loop BB0_3 Depth 2
\tvmovupd\t(%rdi), %ymm0
.LBB0_2:                                # %latch
                                        #   in Loop: Header=BB0_3 Depth=2
\tvfmadd231pd\t%ymm1, %ymm2, %ymm0
\tvmovupd\t%ymm0, 32(%rsp)                # 32-byte Spill
.LBB0_3:                                # %inner
                                        #   Parent Loop BB0_1 Depth=1
                                        # =>  This Inner Loop Header: Depth=2
\tvmulpd\t%ymm0, %ymm0, %ymm1
\tvpermilpd\t$1, %xmm1, %xmm2
\tjne\t.LBB0_2
# %bb.4:                                #   in Loop: Header=BB0_1 Depth=1
\taddl\t$1, %eax
\tjne\t.LBB0_1
# %bb.5:
\tretq
"""


def test_loops_count_their_inner_loops_and_blocks_before_the_header():
    found = {h: (d, c) for h, d, c in kernel_asm.loops(ASM)}
    assert set(found) == {"BB0_1", "BB0_3"}
    depth, inner = found["BB0_3"]
    assert depth == 2
    assert dict(inner) == {"fp fma": 1, "spill (stack)": 1, "fp arith": 1, "vector move": 1, "branch": 1}
    depth, outer = found["BB0_1"]
    assert depth == 1
    # the inner loop's 5, the outer header's load, the add and the back branch
    assert sum(outer.values()) == 8
    assert outer["integer"] == 1 and outer["branch"] == 2 and outer["vector move"] == 2


def test_ir_counts_tell_vector_from_scalar_and_count_pointer_reloads():
    ir = """\
  %1 = load double*, double** %0, align 8
  %2 = fmul reassoc ninf nsz <4 x double> %a, %b
  %3 = fadd reassoc ninf nsz double %c, %d
  store double %3, double* %1, align 8
  %4 = load double*, double** %0, align 8
  store <4 x double> %2, <4 x double>* %5, align 8
"""
    assert kernel_asm.ir_counts(ir) == {
        "vector fp operations": 1,
        "scalar fp operations": 1,
        "vector stores": 1,
        "scalar stores": 1,
        "ndarray pointer loads": 2,
    }
