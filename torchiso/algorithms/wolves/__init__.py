"""GWO and its variants: IGWO (dimension learning) and CGWO (chaotic maps)."""
