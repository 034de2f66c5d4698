"""Melanoma classification (thesis section 5.2): PH2 images -> 16 features -> D-VPLD / F-VPLD / ANN.

* :mod:`.ph2` -- the PH2 folder and table; :mod:`.synthetic` -- SYNTHETIC stand-in images;
* :mod:`.pipeline`, :mod:`.features` -- CLAHE, dull razor, median, k-means + Otsu, orientation;
  the ABCD and GLCM features;
* :mod:`.dataset` -- extraction with augmentation, ``features.npz``, the split, normalisation;
* :mod:`.classifiers`, :mod:`.fastfit` -- the three classifiers, training accuracy (fused on soft);
* :mod:`.evolution`, :mod:`.plots`, :mod:`.bench` -- runs, results files, the benchmark.

``task.toml`` holds every constant the thesis leaves open, with its reason.
"""
