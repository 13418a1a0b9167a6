"""Write tisim/kernels/entry.py, the kernels' signatures, from the array table in tisim/kernels/arrays.py.

python tools/gen_kernels.py          # rewrite it
python tools/gen_kernels.py --check  # exit 1 if it is not current
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from tisim.kernels.arrays import entry_source  # noqa: E402

PATH = Path(__file__).resolve().parents[1] / "tisim" / "kernels" / "entry.py"

if __name__ == "__main__":
    text = entry_source()
    if "--check" in sys.argv[1:]:
        current = PATH.read_text() if PATH.exists() else ""
        sys.exit(0 if current == text else 1)
    PATH.write_text(text)
    print(f"wrote {PATH}")
