"""The ground of a scenario (see ``README.md`` here): one protocol (:mod:`.protocol`), the paper's
analytic terrain of eqs. (1)-(3) (:mod:`.analytic`), elevation grids and their bilinear surface
(:mod:`.grid`, :mod:`.pixel_map`), the terrain of a scenario from elevation data
(:mod:`.elevation`) and the loaders of its sources (:mod:`.loaders`).
"""

from .analytic import PAPER_COEFFICIENTS, PAPER_PEAKS, AnalyticSurface, Peak, Terrain, wants_grad
from .elevation import TERRAIN_SOURCES, RasterTerrain, load_terrain
from .grid import ElevationGrid, RasterSurface, bilinear_sample
from .loaders import LOADERS, jacksboro_dem_path, load_array, load_geotiff, load_jacksboro_dem
from .pixel_map import PixelMap, fit_pixel_map, monomials
from .protocol import Ground, GroundError, RasterError, Surface

__all__ = [
    "LOADERS",
    "PAPER_COEFFICIENTS",
    "PAPER_PEAKS",
    "TERRAIN_SOURCES",
    "AnalyticSurface",
    "ElevationGrid",
    "Ground",
    "GroundError",
    "Peak",
    "PixelMap",
    "RasterError",
    "RasterSurface",
    "RasterTerrain",
    "Surface",
    "Terrain",
    "bilinear_sample",
    "fit_pixel_map",
    "jacksboro_dem_path",
    "load_array",
    "load_geotiff",
    "load_jacksboro_dem",
    "load_terrain",
    "monomials",
    "wants_grad",
]
