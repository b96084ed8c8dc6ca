"""Training, export and evaluation of the two pose models (PyTorch: the ``train`` extra).

- :mod:`gaitlab.train.dataset` — session caches from simulated bags or Smart Walker Database
  trials (numpy only);
- :mod:`gaitlab.train.models`, :mod:`~gaitlab.train.losses`, :mod:`~gaitlab.train.augment`,
  :mod:`~gaitlab.train.loop`, :mod:`~gaitlab.train.export` — the networks, their training and
  ONNX export (PyTorch);
- :mod:`gaitlab.train.evaluate` — the paper's tables on a test set (onnxruntime only).

Nothing is imported here, so ``gaitlab.train.evaluate`` and ``gaitlab.train.dataset`` work
without PyTorch installed.
"""
