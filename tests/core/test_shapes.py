"""core.shapes.broadcast_shapes is torch.broadcast_shapes on integer shapes, without its import."""

import itertools
import subprocess
import sys

import pytest
import torch

from torchiso.core.shapes import broadcast_shapes


def test_it_agrees_with_torch_on_every_small_case():
    sizes = [(), (1,), (3,), (2, 1), (1, 3), (2, 3), (4, 1, 1), (0,), (1, 0)]
    for shapes in itertools.product(sizes, repeat=3):
        try:
            want = torch.broadcast_shapes(*shapes)
        except RuntimeError:
            with pytest.raises(RuntimeError, match="do not broadcast"):
                broadcast_shapes(*shapes)
            continue
        assert broadcast_shapes(*shapes) == want, shapes
    assert broadcast_shapes(5, (2, 1)) == torch.Size([2, 5]) and broadcast_shapes() == torch.Size([])


def test_a_box_is_built_without_the_symbolic_shape_machinery():
    code = ("import sys; from torchiso.core.box import Box; import torch; "
            "Box(torch.zeros(3, 4), torch.ones(3, 4), batch_shape=(2, 3)); "
            "print('sympy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
