"""Melanoma task (thesis 5.2): features on shapes with known values, PH2 loader, bad input,
classifiers (fused path equal to the Evaluator path), determinism, the CLI.

All images here are SYNTHETIC (drawn by the tests or by tasks/melanoma/synthetic.py).
"""

import itertools
import json
import math

import cv2
import numpy as np
import pytest
from vpld_hw.tasks.melanoma.classifiers import confusion, make_classifier, thermometer
from vpld_hw.tasks.melanoma.config import load_config
from vpld_hw.tasks.melanoma.dataset import (
    Dataset,
    build_features,
    load_features,
    make_dataset,
    save_features,
    split,
)
from vpld_hw.tasks.melanoma.evolution import evolve_run
from vpld_hw.tasks.melanoma.fastfit import Scorer
from vpld_hw.tasks.melanoma.features import (
    FEATURE_NAMES,
    glcm_features,
    lesion_features,
)
from vpld_hw.tasks.melanoma.ph2 import load_ph2, parse_table
from vpld_hw.tasks.melanoma.synthetic import synthetic_cases, write_synthetic_ph2

from vpld_hw.backends import open_evaluator
from vpld_hw.errors import VpldError
from vpld_hw.evolve import GA

CFG = load_config()
TINY = (120, 160)  # small SYNTHETIC images keep the pipeline tests fast
F = {n: i for i, n in enumerate(FEATURE_NAMES)}


def feats(img, mask):
    return lesion_features(img, mask, CFG)


def canvas(n=301, colour=(60, 90, 140)):
    return np.full((n, n, 3), colour, np.uint8), np.zeros((n, n), np.uint8)


# ------------------------------------------------------------------ features with known values


def test_disc_is_symmetric_and_compact():
    img, m = canvas()
    r = 100
    cv2.circle(m, (147, 156), r, 255, -1)
    f = feats(img, m)
    # quantisation of a digital disc: at most its boundary pixels (~2 pi r of pi r^2) can differ
    assert f[F["A1"]] < 2 / r and f[F["A2"]] < 2 / r
    assert abs(f[F["B2"]] - 1.0) < 0.01  # eq. 5.8: 1 for a circle
    assert f[F["D2"]] < 0.01 * 2 * r  # Q = q
    area = (m > 0).sum()
    assert f[F["D1"]] == pytest.approx(2 * r, rel=0.01)
    assert f[F["B1"]] == pytest.approx(area / (2 * math.pi * r), rel=0.01)  # A / P = r / 2


@pytest.mark.parametrize("angle", [0, 30, 105])
def test_ellipse_d2_is_major_minus_minor(angle):
    img, m = canvas(361)
    a, b = 150, 60  # semi-axes: Q = 300, q = 120
    cv2.ellipse(m, (180, 175), (a, b), angle, 0, 360, 255, -1)
    f = feats(img, m)
    assert f[F["D2"]] == pytest.approx(2 * a - 2 * b, rel=0.01)
    assert f[F["D1"]] == pytest.approx((2 * math.sqrt(a * b) + (a + b)) / 2, rel=0.01)
    ramanujan = math.pi * (3 * (a + b) - math.sqrt((3 * a + b) * (a + 3 * b)))
    assert f[F["B2"]] == pytest.approx(4 * math.pi * math.pi * a * b / ramanujan**2, rel=0.02)
    assert f[F["A1"]] < 0.03 and f[F["A2"]] < 0.03  # an ellipse is symmetric about both axes


def test_asymmetry_along_the_major_axis():
    img, m = canvas(401)
    # a big and a small disc on one line: symmetric about that line (x axis after orientation), not across it
    cv2.circle(m, (150, 200), 80, 255, -1)
    cv2.circle(m, (260, 200), 45, 255, -1)
    f = feats(img, m)
    assert f[F["A1"]] < 0.03
    assert f[F["A2"]] > 0.2


def _paint(img, mask, parts):
    """Colour the lesion pixels in order: parts = [(rgb, count), ...]; returns the counts."""
    ys, xs = np.nonzero(mask)
    start = 0
    for rgb, count in parts:
        img[ys[start : start + count], xs[start : start + count]] = rgb[::-1]
        start += count


def test_colour_score_of_table_5_6_patches():
    img, m = canvas(301, (230, 230, 230))
    cv2.circle(m, (150, 150), 120, 255, -1)
    n = int((m > 0).sum())
    six = [(230, 230, 230), (180, 45, 45), (180, 120, 90), (100, 60, 40), (60, 80, 200), (30, 30, 30)]
    _paint(img, m, [(c, n // 6 + (1 if i < n % 6 else 0)) for i, c in enumerate(six)])
    assert feats(img, m)[F["C1"]] == pytest.approx(6.0)  # each colour on 1/6 >= 5 % of the lesion
    # white half, red on 3 %, black on the rest: 1 + 3/5 + 1
    n_r = round(0.03 * n)
    _paint(img, m, [((255, 255, 255), n // 2), ((200, 45, 45), n_r), ((30, 30, 30), n - n // 2 - n_r)])
    assert feats(img, m)[F["C1"]] == pytest.approx(2.0 + (100.0 * n_r / n) / 5.0)


def test_mean_colour_shares():
    img, m = canvas(201, (40, 80, 160))  # BGR: R 160, G 80, B 40
    cv2.circle(m, (100, 100), 70, 255, -1)
    f = feats(img, m)
    assert (f[F["C2"]], f[F["C3"]], f[F["C4"]]) == pytest.approx((160 / 280, 80 / 280, 40 / 280))
    assert f[F["C1"]] == 0.0  # R 160 is above dark brown's 143 and B 40 below light brown's 48


def test_glcm_of_uniform_and_striped_lesions():
    mask = np.zeros((60, 80), bool)
    mask[10:50, 10:70] = True
    grey = np.full(mask.shape, 90, np.uint8)
    dis, cor, con, energy, hom = glcm_features(grey, mask, CFG)
    assert (dis, con, energy, hom) == (0.0, 0.0, 1.0, 1.0)
    stripes = np.where(np.arange(80) % 2 == 0, 0, 100).astype(np.uint8)[None, :].repeat(60, 0)
    dis, cor, con, energy, hom = glcm_features(stripes, mask, CFG)
    # offset 3 (odd) along the rows: every pair is (0, 100) or (100, 0)
    assert dis == pytest.approx(100.0) and con == pytest.approx(1e4)
    assert hom == pytest.approx(1 / (1 + 1e4)) and cor == pytest.approx(-1.0)
    # 57 pairs per row (columns 10..66 to 13..69): 29 start on an even (0) column, 28 on an odd one
    assert energy == pytest.approx(math.sqrt(29**2 + 28**2) / 57)


def test_pixels_outside_the_lesion_do_not_count_in_the_glcm():
    mask = np.zeros((60, 80), bool)
    mask[10:50, 10:70] = True
    grey = np.full(mask.shape, 90, np.uint8)
    noisy = grey.copy()
    noisy[~mask] = np.random.default_rng(0).integers(0, 256, (~mask).sum())
    assert np.array_equal(glcm_features(grey, mask, CFG), glcm_features(noisy, mask, CFG))


# ------------------------------------------------------------------ PH2 loader


def test_parse_ph2_table_with_legend(tmp_path):
    p = tmp_path / "PH2_dataset.txt"
    p.write_text(
        "||   Name || Histological Diagnosis || Clinical Diagnosis || Asymmetry | Pigment Network ||  Colors ||\n"
        "|| IMD003 ||                        ||                  0 ||         0 |               T ||  4 ||\n"
        "|| IMD058 ||   Melanoma             ||                  2 ||         2 |               A ||  1  5 ||\n"
        "|| IMD101 ||                        ||                  1 ||         1 |               T ||  3 ||\n"
        "\nLegends:\n Clinical Diagnosis: 0 - Common Nevus; 1 - Atypical Nevus; 2 - Melanoma\n"
    )
    assert parse_table(p) == [("IMD003", 0), ("IMD058", 2), ("IMD101", 1)]


def test_ph2_loader_on_a_synthetic_ph2_folder(tmp_path):
    root = write_synthetic_ph2(tmp_path / "ph2", 10, seed=3, size=TINY)
    cases = load_ph2(root)
    assert [c.name for c in cases] == [f"synthetic{i:03d}" for i in range(1, 11)]
    assert [c.diagnosis for c in cases] == [0] * 4 + [1] * 4 + [2] * 2
    assert all(c.synthetic and c.mask is not None and c.image.is_file() for c in cases)
    assert cases[0].image.parts[-3:] == ("synthetic001", "synthetic001_Dermoscopic_Image", "synthetic001.bmp")


def test_a_folder_that_is_not_ph2_is_refused(tmp_path):
    with pytest.raises(VpldError, match="does not look like PH2"):
        load_ph2(tmp_path)
    (tmp_path / "PH2_dataset.xlsx").write_bytes(b"PK")
    with pytest.raises(VpldError, match="save it as text"):
        load_ph2(tmp_path)
    (tmp_path / "PH2_dataset.txt").write_text("just some text\n")
    with pytest.raises(VpldError, match="not a PH2 table"):
        load_ph2(tmp_path)
    (tmp_path / "PH2_dataset.txt").write_text("|| Name || Clinical Diagnosis ||\n|| IMD001 || 7 ||\n")
    with pytest.raises(VpldError, match="Clinical Diagnosis"):
        load_ph2(tmp_path)


# ------------------------------------------------------------------ bad input: warnings naming the file


def test_bad_images_are_skipped_with_a_warning_naming_the_file(tmp_path):
    root = write_synthetic_ph2(tmp_path / "ph2", 6, seed=1, size=TINY)
    imgs = root / "PH2 Dataset images"
    bad_img = imgs / "synthetic001" / "synthetic001_Dermoscopic_Image" / "synthetic001.bmp"
    bad_img.write_text("not an image")
    bad_mask = imgs / "synthetic002" / "synthetic002_lesion" / "synthetic002_lesion.bmp"
    cv2.imwrite(str(bad_mask), np.zeros((10, 10), np.uint8))
    blank = imgs / "synthetic003" / "synthetic003_Dermoscopic_Image" / "synthetic003.bmp"
    cv2.imwrite(str(blank), np.full((*TINY, 3), 200, np.uint8))  # no lesion to segment
    warnings = []
    fs = build_features(load_ph2(root), CFG, seed=0, warn=warnings.append)
    text = "\n".join(warnings)
    assert str(bad_img) in text and "not an image" in text
    assert str(bad_mask) in text and "wrong size" in text
    assert str(blank) in text and "empty lesion" in text
    assert len(warnings) == 3
    assert set(fs.sources) == {"synthetic004", "synthetic005", "synthetic006"}
    assert np.isfinite(fs.features).all()
    assert {s[0] for s in fs.skipped} == {str(bad_img), str(bad_mask), str(blank)}


@pytest.fixture(scope="module")
def synth_features(tmp_path_factory):
    cases, images = synthetic_cases(16, seed=5, size=TINY)
    fs = build_features(cases, CFG, seed=0, images=images)
    path = tmp_path_factory.mktemp("mel") / "features.npz"
    save_features(path, fs)
    return fs, path


def test_features_file_round_trip_and_balance(synth_features):
    fs, path = synth_features
    back = load_features(path, CFG)
    assert np.array_equal(back.features, fs.features) and list(back.names) == list(fs.names)
    assert back.synthetic and back.extractor_version == CFG.extractor_version
    n_ben = int((fs.diagnosis < 2).sum())
    # melanomas augmented up to the benign count (minus any augmented copy that failed, warned)
    assert int(fs.labels.sum()) + len(fs.skipped) == n_ben
    assert all("~aug" in n for n in fs.names if n not in fs.sources)


def test_features_from_another_extractor_version_are_refused(synth_features, tmp_path):
    _, path = synth_features
    other = CFG.with_values(median_kernel=7)
    assert other.extractor_version != CFG.extractor_version
    with pytest.raises(VpldError, match="another feature extractor version") as err:
        load_features(path, other)
    assert err.value.field == "extractor_version"
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"nope")
    with pytest.raises(VpldError, match="not a features file"):
        load_features(junk, CFG)


def test_split_is_stratified_grouped_and_seeded(synth_features):
    fs, _ = synth_features
    tr, te = split(fs, 7, 0.75)
    assert set(fs.sources[tr]).isdisjoint(fs.sources[te])  # augmented copies stay with their source
    assert np.array_equal(np.sort(np.concatenate([tr, te])), np.arange(len(fs)))
    for cls in (0, 1):
        n_src = len(set(fs.sources[fs.labels == cls]))
        assert len(set(fs.sources[tr][fs.labels[tr] == cls])) == round(0.75 * n_src)
    assert np.array_equal(split(fs, 7, 0.75)[0], tr)
    assert not np.array_equal(split(fs, 8, 0.75)[0], tr)
    ds = make_dataset(fs, CFG, 7)
    assert ds.x_train.min() >= 0.0 and ds.x_train.max() <= 1.0 and ds.x_test.min() >= 0 and ds.x_test.max() <= 1
    assert np.allclose(ds.x_train.min(axis=0)[np.ptp(fs.features[tr], axis=0) > 0], 0.0)


def test_feature_extraction_is_deterministic():
    cases, images = synthetic_cases(5, seed=2, size=TINY)
    a = build_features(cases, CFG, seed=4, images=images)
    b = build_features(cases, CFG, seed=4, images=images)
    c = build_features(cases, CFG, seed=5, images=images)
    assert np.array_equal(a.features, b.features) and list(a.names) == list(b.names)
    assert not np.array_equal(a.features[-1], c.features[-1])  # another seed: another augmentation


# ------------------------------------------------------------------ classifiers


def test_thermometer_code_of_table_5_8():
    x = np.array([[0.0, 0.1, 0.125, 0.13, 0.5, 0.51, 0.875, 0.9, 1.0] + [0.0] * 7])
    bits = thermometer(x)
    assert bits.shape == (1, 128)
    assert bits.reshape(16, 8)[:9].sum(axis=1).tolist() == [0, 1, 1, 2, 4, 5, 7, 8, 8]
    assert bits[0, 8:16].tolist() == [1, 0, 0, 0, 0, 0, 0, 0]  # 0.1 -> 0000 0001 (bit 0 first)


@pytest.mark.parametrize("kind, log10", [("dvpld", math.log10(1.84e211)), ("fvpld", math.log10(4.31e116)),
                                         ("ann", 743 + math.log10(8.55))])
def test_search_spaces_match_the_thesis(kind, log10):
    assert make_classifier(kind, CFG).spec.search_space_log10 == pytest.approx(log10, abs=0.005)


def _random_data(n=150, seed=0):
    rng = np.random.default_rng(seed)
    x = rng.random((n, 16))
    return x, (x[:, 0] + x[:, 5] * x[:, 9] > 0.8).astype(np.int8)


def _derived(tmp_path, base, **changes):
    """A chapter-6 architecture derived the campaign's way (base_arch + layers / fe_table), as a TOML file."""
    from vpld_hw.campaign.config import derive_arch

    name, text = derive_arch(base, changes, "test", "grid[0]")
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return path


# (controller, derived [vpld] changes or the ANN's options): the thesis's variants, section 6.4 / appendix A.4
VARIANTS = {
    "dvpld": ("dvpld", {}),
    "d-16-1-logic31": ("dvpld", {"layers": [16, 1], "fe_table": "logic31"}),
    "d-16-3-logic21": ("dvpld", {"layers": [16, 3]}),
    "d-16-9-logic31": ("dvpld", {"fe_table": "logic31"}),
    "fvpld": ("fvpld", {}),
    "f-16-1-sigmoid": ("fvpld", {"layers": [16, 1]}),
    "f-16-1-clamp2": ("fvpld", {"layers": [16, 1], "fe_table": "arith21-clamp2"}),
    "f-16-3-clamp2": ("fvpld", {"fe_table": "arith21-clamp2"}),
    "ann": ("ann", {}),
    "ann-16-16-1-tanh": ("ann", {"outputs": 1}),
    "ann-16-16-3-sigmoid": ("ann", {"activation": "sigmoid"}),
    "ann-16-16-1-sigmoid": ("ann", {"outputs": 1, "activation": "sigmoid"}),
    "ann-16-8-3-tanh": ("ann", {"hidden": 8}),
}


def _variant(name, tmp_path):
    kind, changes = VARIANTS[name]
    if kind == "ann":
        return make_classifier(kind, CFG, **changes)
    base = {"dvpld": "melanoma-d-16-9", "fvpld": "melanoma-f-16-3"}[kind]
    return make_classifier(kind, CFG, str(_derived(tmp_path, base, **changes)) if changes else None)


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_fused_soft_path_equals_the_evaluator_path(variant, tmp_path):
    clf = _variant(variant, tmp_path)
    kind = clf.kind
    x, y = _random_data()
    with open_evaluator(clf.arch, "soft") if clf.arch is not None else _null() as ev:
        fused = Scorer(clf, x, y, ev)
        plain = Scorer(clf, x, y, ev, fused=False)
        assert fused.fused and not plain.fused
        ga = GA(clf.spec, 24, 0.005, seed=3)
        for g in range(50):  # across generations: the unit cache hits, misses and evicts
            flat = ga.ask_flat()
            if kind != "dvpld":
                assert np.array_equal(fused.scores_fused(flat), plain.outputs(flat))
            f = fused.fitness(flat)
            assert np.array_equal(f, plain.fitness(flat))
            ga.tell(f)
        if kind != "dvpld":
            assert fused.cache.hits > 0 and fused.cache.misses > 0


class _null:
    def __enter__(self):
        return None

    def __exit__(self, *a):
        return False


# (outputs, bits -> classifier output): 16-9 the mean of the 3 group sums (Fig. 6-16), 16-3 the sum of its
# 3 bits (Fig. 6-17), 16-1 the bit (section 6.4.1)
DVPLD_GROUPS = [
    (9, [1, 0, 0, 0, 0, 0, 0, 0, 0], 1 / 3), (9, [1, 0, 0, 0, 1, 0, 0, 0, 0], 2 / 3),
    (9, [1, 1, 1, 1, 1, 1, 1, 1, 1], 3.0), (9, [1, 1, 0, 0, 0, 0, 0, 0, 1], 1.0),
    (3, [0, 0, 0], 0.0), (3, [0, 1, 0], 1.0), (3, [1, 0, 1], 2.0), (3, [1, 1, 1], 3.0),
    (1, [0], 0.0), (1, [1], 1.0),
]


@pytest.mark.parametrize("n_out, bits, want", DVPLD_GROUPS)
def test_dvpld_output_groups_and_threshold(n_out, bits, want, tmp_path):
    arch = None if n_out == 9 else str(_derived(tmp_path, "melanoma-d-16-9", layers=[16, n_out]))
    clf = make_classifier("dvpld", CFG, arch)
    assert clf.arch.outputs == n_out

    class Fixed:  # an evaluator returning chosen output bits
        backend = "test"

        def __init__(self, bits):
            self.bits = np.asarray(bits, dtype=np.uint8)

        def evaluate(self, configs, inputs):
            return np.broadcast_to(self.bits, (configs.shape[0], inputs.shape[0], n_out))

    flat = clf.spec.random_flat(1, np.random.default_rng(0))
    x = clf.encode(np.zeros((2, 16)))
    out = clf.outputs(Fixed(bits), flat, x)
    assert out[0, 0] == pytest.approx(want)
    assert bool(out[0, 0] > clf.threshold) == (want > 0.5)  # threshold 0.5 (task.toml [classify])


@pytest.mark.parametrize("kind, layers", [("dvpld", [16, 2]), ("dvpld", [16, 4]), ("fvpld", [16, 2])])
def test_vpld_outputs_must_be_one_or_groups_of_three(kind, layers, tmp_path):
    base = {"dvpld": "melanoma-d-16-9", "fvpld": "melanoma-f-16-3"}[kind]
    with pytest.raises(VpldError, match="1 or a multiple of 3 outputs") as err:
        make_classifier(kind, CFG, str(_derived(tmp_path, base, layers=layers)))
    assert err.value.field == "architecture"


def test_fvpld_threshold_follows_the_output_function(tmp_path):
    sig = make_classifier("fvpld", CFG)
    clamp = make_classifier("fvpld", CFG, str(_derived(tmp_path, "melanoma-f-16-3", fe_table="arith21-clamp2")))
    relu = make_classifier("fvpld", CFG, str(_derived(tmp_path, "melanoma-f-16-3", fe_table="arith21-relu")))
    assert (sig.threshold, clamp.threshold, relu.threshold) == (0.5, 0.5, 0.5)
    other = CFG.with_values(fvpld_threshold={"clamp2": 0.0, "sigmoid": 0.25}, threshold=0.75)
    assert make_classifier("fvpld", other, str(clamp.arch.source)).threshold == 0.0
    assert make_classifier("fvpld", other).threshold == 0.25
    assert make_classifier("fvpld", other, str(relu.arch.source)).threshold == 0.75  # not listed: threshold
    assert make_classifier("ann", other).threshold == 0.75
    for bad, field in (({"tanh": 0.5}, "classify.fvpld_threshold.tanh"),
                       ({"clamp2": "high"}, "classify.fvpld_threshold.clamp2")):
        with pytest.raises(VpldError) as err:
            CFG.with_values(fvpld_threshold=bad)
        assert err.value.field == field


def test_ann_variants_and_their_options():
    for opts, name, acts in (({}, "16-16-3", "tanh"), ({"outputs": 1}, "16-16-1", "tanh"),
                             ({"activation": "sigmoid", "hidden": 4}, "16-4-3", "sigmoid")):
        clf = make_classifier("ann", CFG, **opts)
        assert str(clf.net) == name and clf.net.activations == (acts, acts) and clf.meta()["activation"] == acts
    # appendix A.4's search spaces follow: 201 ** (17 * 16 + 17 * outputs)
    assert make_classifier("ann", CFG, outputs=1).spec.search_space_log10 == pytest.approx(289 * math.log10(201))
    for opts, option in (({"outputs": 2}, "--ann-outputs"), ({"activation": "relu"}, "--activation"),
                         ({"hidden": 0}, "--hidden")):
        with pytest.raises(VpldError) as err:
            make_classifier("ann", CFG, **opts)
        assert err.value.field == option
    with pytest.raises(VpldError) as err:
        make_classifier("fvpld", CFG, activation="sigmoid")
    assert err.value.field == "--activation"


def test_confusion_counts():
    c = confusion(np.array([1, 1, 0, 0, 1]), np.array([1, 0, 0, 1, 1]))
    assert (c["TP"], c["FP"], c["FN"], c["TN"]) == (2, 1, 1, 1)
    assert c["sensitivity"] == pytest.approx(2 / 3) and c["specificity"] == pytest.approx(0.5)


def _dataset(n=120, seed=0):
    x, y = _random_data(n, seed)
    k = int(0.75 * n)
    return Dataset(x[:k], y[:k], x[k:], y[k:], np.array([f"synthetic{i}" for i in range(k)]),
                   np.array([f"synthetic{i}" for i in range(k, n)]), True, {})


@pytest.mark.parametrize("kind", ["dvpld", "fvpld", "ann"])
def test_evolution_is_deterministic_and_improves(kind):
    clf = make_classifier(kind, CFG)
    data = _dataset()
    with open_evaluator(clf.arch, "soft") if clf.arch is not None else _null() as ev:
        a = evolve_run(clf, data, ev, 11, generations=40, population=20, mutation_rate=0.005)
        b = evolve_run(clf, data, ev, 11, generations=40, population=20, mutation_rate=0.005)
        c = evolve_run(clf, data, ev, 12, generations=40, population=20, mutation_rate=0.005)
    assert a.best_fitness_per_generation == b.best_fitness_per_generation
    assert a.test_accuracy_per_generation == b.test_accuracy_per_generation
    assert a.best_fitness_per_generation != c.best_fitness_per_generation
    h = a.best_fitness_per_generation
    assert all(u <= v for u, v in itertools.pairwise(h)) and h[-1] > h[0]
    assert len(a.test_accuracy_per_generation) == len(h) == a.generations + 1
    assert a.train_confusion["accuracy"] == pytest.approx(h[-1])
    assert a.test_confusion["accuracy"] == pytest.approx(a.test_accuracy)
    assert h[a.generation_of_best] == h[-1] and (a.generation_of_best == 0 or h[a.generation_of_best - 1] < h[-1])


# ------------------------------------------------------------------ CLI


def test_cli_evolve_short_run(cli, synth_features, tmp_path):
    _, path = synth_features
    out = tmp_path / "run"
    code, stdout, err = cli("evolve", "melanoma", "--controller", "dvpld,ann", "--features", path, "--runs", 2,
                            "--generations", 15, "--seed", 3, "--out", out)
    assert code == 0, err
    for name in ("accuracy.png", "violins.png", "confusion.png", "dvpld/results.json", "ann/fitness.png",
                 "ann/best_genome.json"):
        assert (out / name).is_file(), name
    d = json.loads((out / "dvpld" / "results.json").read_text())
    assert d["title"].startswith("SYNTHETIC") and d["meta"]["data"] == "SYNTHETIC"
    assert [r["seed"] for r in d["runs"]] == [3, 4]
    r = d["runs"][0]
    assert len(r["test_accuracy_per_generation"]) == len(r["train_accuracy_per_generation"]) == r["generations"] + 1
    assert set(d["summary"]["melanoma"]) >= {"generations_to_best", "train_accuracy_percent", "test_accuracy_percent"}
    assert "SYNTHETIC" in stdout


@pytest.mark.parametrize("controller, derive, options, meta", [
    ("dvpld", ("melanoma-d-16-9", {"layers": [16, 3]}), [],
     {"arch": "melanoma-d-16-9.layers_16-3", "fe_table": "logic21", "outputs": 3}),
    ("fvpld", ("melanoma-f-16-3", {"layers": [16, 1], "fe_table": "arith21-clamp2"}), [],
     {"arch": "melanoma-f-16-3.layers_16-1.fe_table_arith21-clamp2", "fe_table": "arith21-clamp2", "outputs": 1,
      "threshold": 0.5}),
    ("ann", None, ["--hidden", 16, "--ann-outputs", 1, "--activation", "sigmoid"],
     {"ann": "16-16-1", "activation": "sigmoid"}),
])
def test_cli_evolve_chapter6_variants(cli, synth_features, tmp_path, controller, derive, options, meta):
    _, path = synth_features
    if derive is not None:
        options = ["--arch", _derived(tmp_path, derive[0], **derive[1])]
    out = tmp_path / "run"
    code, _, err = cli("evolve", "melanoma", "--controller", controller, "--features", path, "--generations", 6,
                       "--population", 10, "--seed", 2, *options, "--out", out)
    assert code == 0, err
    d = json.loads((out / "results.json").read_text())
    assert {k: d["meta"][k] for k in meta} == meta
    r = d["runs"][0]
    assert r["generations"] == 6 or r["best_fitness"] == 1.0
    g = json.loads((out / "best_genome.json").read_text())
    genes = {k: np.asarray(v) for k, v in g["genome"].items()}
    if controller == "ann":
        assert genes["ann.L2"].shape == (1, 17)  # one output neuron: 16 weights and a bias
    else:
        assert sum(v.shape[0] for v in genes.values()) == 16 + meta["outputs"]  # FABs of both layers


def test_cli_ann_options_refused_and_checked(cli, synth_features, tmp_path):
    _, path = synth_features
    out = tmp_path / "none"
    for args, option in ((["--controller", "dvpld", "--hidden", 8], "--hidden"),
                         (["--controller", "fvpld", "--activation", "sigmoid"], "--activation"),
                         (["--controller", "dvpld,fvpld", "--ann-outputs", 1], "--ann-outputs"),
                         (["--controller", "ann", "--ann-outputs", 2], "--ann-outputs"),
                         (["--controller", "ann", "--activation", "relu"], "--activation"),
                         (["--controller", "ann", "--hidden", 0], "--hidden"),
                         (["--controller", "dvpld", "--arch", _derived(tmp_path, "melanoma-d-16-9", layers=[16, 2])],
                          "architecture")):
        code, _, err = cli("evolve", "melanoma", *args, "--features", path, "--generations", 2, "--out", out)
        assert code == 2 and option in err and not out.exists(), (args, err)


def test_cli_bad_input_exits_2_without_output(cli, synth_features, tmp_path):
    _, path = synth_features
    out = tmp_path / "none"
    stale = tmp_path / "stale.npz"
    fs = load_features(path, CFG)
    fs.extractor_version = "melanoma-features/0+000000000000"
    save_features(stale, fs)
    code, _, err = cli("evolve", "melanoma", "--controller", "fvpld", "--features", stale, "--out", out)
    assert code == 2 and "extractor_version" in err and not out.exists()
    code, _, err = cli("evolve", "melanoma", "--controller", "ann", "--features", path, "--backend", "soft-fixed",
                       "--out", out)
    assert code == 2 and "--backend" in err and not out.exists()
    code, _, err = cli("evolve", "melanoma", "--controller", "cnn", "--features", path, "--out", out)
    assert code == 2 and not out.exists()
    code, _, err = cli("features", "melanoma", "--data", tmp_path, "--out", tmp_path / "f.npz")
    assert code == 2 and "does not look like PH2" in err and not (tmp_path / "f.npz").exists()


def test_cli_features_on_a_synthetic_ph2_folder(cli, tmp_path):
    code, _, err = cli("features", "melanoma-synthetic", "--out", tmp_path / "ph2", "-n", 6, "--seed", 2)
    assert code == 0, err
    assert "SYNTHETIC" in (tmp_path / "ph2" / "SYNTHETIC.txt").read_text()
    code, stdout, err = cli("features", "melanoma", "--data", tmp_path / "ph2", "--out", tmp_path / "f.npz",
                            "--masks", "ph2")
    assert code == 0, err
    fs = load_features(tmp_path / "f.npz", CFG)
    assert fs.synthetic and fs.masks == "ph2" and all(n.startswith("synthetic") for n in fs.names)
    assert (fs.dice[: len(set(fs.sources))] == 1.0).all()  # the expert masks are the masks used
    assert "SYNTHETIC" in stdout


def test_unit_cache_never_returns_another_rows_values():
    from vpld_hw.tasks.melanoma.fastfit import UnitCache

    def compute(rows):
        return rows.astype(np.float64) @ np.array([[1.0, 0.5], [10.0, 0.25], [100.0, 0.125]])

    cache = UnitCache(compute, 2, 3, capacity=4, keep=1)
    rng = np.random.default_rng(0)
    for step in range(30):  # small capacity: slots are reused and the cache grows
        rows = rng.integers(0, 5, (12, 3)).astype(np.int32)
        vals, slots = cache.lookup(rows)
        assert np.array_equal(vals[slots], compute(rows))
    assert cache.hits > 0 and cache.misses > 0 and cache.vals.shape[0] > 4
    cache.mult[:] = 0  # every row now has the same hash: found by key, refused by the stored genes
    for step in range(5):
        rows = rng.integers(0, 5, (6, 3)).astype(np.int32)
        vals, slots = cache.lookup(rows)
        assert np.array_equal(vals[slots], compute(rows))
        one = rows[:1].repeat(3, axis=0)
        vals, slots = cache.lookup(one)
        assert np.array_equal(vals[slots], compute(one))


@pytest.mark.parametrize("activation, outputs", [("tanh", 3), ("sigmoid", 3), ("sigmoid", 1)])
def test_ann_decisions_from_activation_bounds_equal_the_exact_outputs(activation, outputs):
    """The fused ANN count takes a decision from activation bounds where they settle it: the bounds hold,
    and near the threshold (where they cannot settle it) the count is still the exact outputs' one."""
    import math

    from vpld_hw.tasks.melanoma.fastfit import _act_bounds, _act_grid

    from vpld_hw.ann import ACTIVATIONS, activate

    act = ACTIVATIONS.index(activation)
    exact = math.tanh if activation == "tanh" else (lambda v: 1.0 / (1.0 + math.exp(-v)))
    grid = _act_grid(act)
    rng = np.random.default_rng(4)
    pts = np.concatenate([rng.uniform(-12, 12, 20000), rng.normal(0, 0.7, 20000), np.arange(-2600, 2601) / 256.0,
                          np.nextafter(np.arange(-2600, 2601) / 256.0, 1), [-30.0, 30.0, 0.0, -0.0]])
    for a in pts:
        lo, hi = _act_bounds(a, grid, act)
        assert lo <= exact(a) <= hi and lo <= activate(act, a) <= hi and hi - lo < 0.05
    clf = make_classifier("ann", CFG, activation=activation, outputs=outputs)
    x, y = _random_data(seed=2)
    fused, plain = Scorer(clf, x, y), Scorer(clf, x, y, fused=False)
    g = clf.spec.unflatten(clf.spec.random_flat(40, np.random.default_rng(5)))
    out = g["ann.L2"]
    # output neurons with small weights around a bias near act^-1(0.5) (tanh: 0.549, sigmoid: 0):
    # means right at the threshold
    centre = 155 if activation == "tanh" else 100
    out[:, :, :-1] = 100 + np.random.default_rng(6).integers(-2, 3, out[:, :, :-1].shape) // (
        1 if activation == "tanh" else 2)
    out[:, :, -1] = np.random.default_rng(7).integers(centre - 2, centre + 2, out[:, :, -1].shape)
    flat = clf.spec.flatten(g)
    scores = plain.outputs(flat)
    assert (np.abs(scores - 0.5) < 0.02).mean() > 0.5  # most samples straddle the bounds
    assert len(np.unique(plain.correct(flat))) > 3
    assert np.array_equal(fused.correct(flat), plain.correct(flat))
    assert np.array_equal(fused.correct(flat), ((scores > 0.5) == y).sum(axis=1))
