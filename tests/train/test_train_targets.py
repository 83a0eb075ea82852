"""trt_pose targets and loss, and their round trip through the runtime's peak parser."""

import numpy as np
import pytest
import torch

from softdrone_core.keypoint_model import parse_cmap
from train.targets import generate_cmap, generate_paf, masked_mse, to_map_coords


def test_cmap_peak_is_one_at_the_keypoint_and_falls_as_exp_minus_d2_over_sigma2():
    cmap = generate_cmap(np.array([[[10.0, 5.0]]]), (16, 32), sigma=2.0)
    assert cmap.shape == (1, 16, 32)
    assert cmap[0, 5, 10] == pytest.approx(1.0)
    assert cmap[0, 5, 13] == pytest.approx(np.exp(-9 / 4), rel=1e-5)
    assert cmap[0, 7, 11] == pytest.approx(np.exp(-5 / 4), rel=1e-5)


def test_missing_keypoints_leave_their_channel_empty_and_instances_take_the_max():
    uv = np.array([[[3.0, 3.0], [np.nan, np.nan]], [[3.5, 3.0], [8.0, 8.0]]])
    cmap = generate_cmap(uv, (12, 12), sigma=1.0)
    assert cmap[0].max() == pytest.approx(1.0) and cmap[0].max() <= 1.0
    assert cmap[1, 8, 8] == pytest.approx(1.0)
    assert generate_cmap(uv[:1], (12, 12), 1.0)[1].max() == 0.0


@pytest.mark.parametrize("refine", ["centroid", "taylor"])
@pytest.mark.parametrize("uv_net", [(41.3, 22.7), (10.0, 50.2), (97.6, 6.1)])
def test_parse_cmap_recovers_the_keypoint_from_its_target(uv_net, refine):
    stride = 4
    uv = np.array([[uv_net]])
    cmap = generate_cmap(to_map_coords(uv, stride), (16, 32), sigma=1.0)
    found, conf = parse_cmap(cmap, threshold=0.1, window=5, stride=stride, refine=refine)
    assert np.allclose(found[0], uv_net, atol=0.35 * stride)  # sub-pixel: well below one cmap pixel
    assert conf[0] > 0.5


def test_taylor_refinement_finds_a_wide_peak_that_the_centroid_pulls_to_the_cell_centre():
    """The shipped detector's peaks: stdev 0.1 of the 32-row map, sigma 3.2 cells, wider than the 5x5 window.
    The window's centroid moves only a fraction of the sub-cell offset; DARK's Taylor step on the smoothed log
    map finds the peak of a Gaussian to a few hundredths of a cell wherever it lies in its cell."""
    rng = np.random.default_rng(3)
    pts = np.column_stack([rng.uniform(20, 90, 40), rng.uniform(8, 24, 40)])  # map pixels, inside
    err = {"centroid": [], "taylor": []}
    for p in pts:
        cmap = generate_cmap(p.reshape(1, 1, 2), (32, 114), sigma=3.2)
        for refine in err:
            uv, _ = parse_cmap(cmap, threshold=0.1, window=5, stride=1, refine=refine)
            err[refine].append(np.abs(uv[0] - p).max())
    assert max(err["taylor"]) < 0.05
    assert np.median(err["centroid"]) > 5 * np.median(err["taylor"])
    assert max(err["centroid"]) > 0.2  # the bias that "taylor" removes: up to ~0.4 of a cell


def test_taylor_refinement_near_and_on_the_map_border():
    """Near the edge the smoothing would see its own reflection (a peak 1.15 cells in moved 0.85 cell towards
    the edge): the step is taken on the map itself there. On the border row there is no central difference
    and the centroid's answer stands."""
    near = generate_cmap(np.array([[[12.3, 1.15]]]), (16, 32), sigma=1.5)
    uv, _ = parse_cmap(near, window=5, stride=1, refine="taylor")
    assert np.allclose(uv[0], (12.3, 1.15), atol=0.02)
    edge = generate_cmap(np.array([[[0.2, 7.0]]]), (16, 32), sigma=1.5)
    a, _ = parse_cmap(edge, window=5, stride=4, refine="taylor")
    b, _ = parse_cmap(edge, window=5, stride=4, refine="centroid")
    assert np.allclose(a, b)


def test_an_unknown_refinement_is_refused():
    from softdrone_core.errors import InputError

    with pytest.raises(InputError, match="unknown sub-pixel refinement 'dark'.*taylor, centroid"):
        parse_cmap(np.zeros((1, 4, 4), np.float32), refine="dark")


def test_paf_holds_unit_vectors_along_the_link_and_nothing_far_away():
    uv = np.array([[[2.0, 4.0], [12.0, 4.0]]])  # horizontal link at row 4
    paf = generate_paf(uv, [(0, 1)], (10, 16), sigma=1.0)
    assert paf.shape == (2, 10, 16)
    assert paf[1, 4, 7] == pytest.approx(1.0)  # x (column) component
    assert paf[0, 4, 7] == pytest.approx(0.0)  # y (row) component
    assert abs(paf[:, 9, :]).max() < 1e-6  # 5 rows away
    assert abs(paf[:, 4, 15]).max() < 1e-3  # beyond the segment end


def test_paf_of_an_invisible_end_is_empty():
    uv = np.array([[[2.0, 4.0], [np.nan, np.nan]]])
    assert np.abs(generate_paf(uv, [(0, 1)], (10, 16), 1.0)).max() == 0.0


def test_masked_mse_ignores_masked_regions_and_handles_empty_paf():
    pred = torch.zeros(1, 2, 4, 4)
    target = torch.zeros(1, 2, 4, 4)
    target[:, :, :2] = 1.0  # error only in the top half
    mask = torch.ones(1, 1, 4, 4)
    assert float(masked_mse(pred, target, mask)) == pytest.approx(0.5)
    mask[:, :, :2] = 0.0
    assert float(masked_mse(pred, target, mask)) == 0.0
    assert float(masked_mse(pred[:, :0], target[:, :0], mask)) == 0.0


def test_peaks_in_the_map_overhang_are_missing_not_detections():
    cmap = generate_cmap(np.array([[[229.0, 10.0], [100.0, 10.0]]]).reshape(1, 2, 2), (64, 232), sigma=1.0)
    uv, conf = parse_cmap(cmap, stride=4, input_size=(912, 256))  # column 229 -> x = 917.5 > 911.5
    assert np.isnan(uv[0]).all() and conf[0] > 0.9
    assert np.isfinite(uv[1]).all()


def test_the_peak_weight_scales_the_cmap_error_under_the_peaks_only():
    """targets.peak_weight w: cmap loss mean(mask (1 + w t) (p - t)^2); w = 0 is trt_pose's plain MSE."""
    import torch

    from train.fit import _loss

    class Net(torch.nn.Module):
        def forward(self, x):
            return torch.zeros(1, 1, 2, 2), torch.zeros(1, 0, 2, 2)

    t = torch.tensor([[[[1.0, 0.0], [0.0, 0.0]]]])  # one peak pixel
    batch = (torch.zeros(1, 3, 8, 8), t, torch.zeros(1, 0, 2, 2), torch.ones(1, 1, 2, 2))
    plain, _, _ = _loss(Net(), batch, torch.device("cpu"), False, False)
    weighted, _, _ = _loss(Net(), batch, torch.device("cpu"), False, False, peak_weight=10.0)
    assert float(plain) == pytest.approx(1.0 / 4) and float(weighted) == pytest.approx(11.0 / 4)
