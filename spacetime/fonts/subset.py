#!/usr/bin/env python3
"""Makes DejaVuSans-subset.ttf, the renderer's label font, from DejaVu Sans.

    python3 subset.py /usr/share/fonts/truetype/dejavu/DejaVuSans.ttf

Needs fontTools (pip install fonttools; 4.69.1 was used). Keeps the glyphs
of printable ASCII, Latin-1, a few dashes, quotes, arrows and signs, and
Greek; drops hinting and the OpenType layout tables (the renderer reads
advances, outlines and the legacy `kern` pairs, nothing else), then copies
the original's `kern` pairs between kept glyphs, which the subsetter drops.
The names are unchanged ("DejaVu Sans": the licence forbids only
"Bitstream", "Vera" and "Arev" in a modified font's name).
"""

import sys

from fontTools import subset
from fontTools.ttLib import TTFont, newTable
from fontTools.ttLib.tables._k_e_r_n import KernTable_format_0

UNICODES = (
    "U+0020-007E,U+00A0-00FF,U+2013-2014,U+2018-201D,U+2022,U+2026,"
    "U+2190-2193,U+2212,U+2248,U+2264-2265,U+0394,U+03B1-03C9"
)
OUT = "DejaVuSans-subset.ttf"


def main(source: str) -> None:
    subset.main([
        source,
        f"--unicodes={UNICODES}",
        "--no-hinting",
        "--drop-tables+=GSUB,GPOS,GDEF,MATH,FFTM",
        "--name-IDs=*",
        f"--output-file={OUT}",
    ])
    original = TTFont(source)
    font = TTFont(OUT)
    kept = set(font.getGlyphOrder())
    pairs = {
        p: v
        for p, v in original["kern"].kernTables[0].kernTable.items()
        if p[0] in kept and p[1] in kept
    }
    table = KernTable_format_0()
    table.version, table.format, table.coverage = 0, 0, 1
    table.kernTable = pairs
    kern = newTable("kern")
    kern.version, kern.kernTables = 0, [table]
    font["kern"] = kern
    font.save(OUT)
    print(f"{OUT}: {len(font.getGlyphOrder())} glyphs, {len(pairs)} kerning pairs")


if __name__ == "__main__":
    main(sys.argv[1])
