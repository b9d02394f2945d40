"""The surrogate, scikit-learn shaped, one module per job.

Per-plane model (the paper's FNN): :mod:`.portable` (the saved model evaluated with numpy alone, and
``predict_porosity``), :mod:`.evaluator` (its forward pass, Rust or numpy), :mod:`.inputs` (input checks),
:mod:`.estimator` (``PorosityFNN``), :mod:`.model_selection` (splits, the hidden size by cross-validation),
:mod:`.datasets` (the paper's eight datasets), :mod:`.training` (``train_dataset``, ``evaluate_model``),
:mod:`.baselines`, :mod:`.toy` (toy data), :mod:`.onnx`. Sample-level model (v2): :mod:`.features`,
:mod:`.domain`, :mod:`.sample_model`, :mod:`.selection`, :mod:`.skill`, :mod:`.campaign_data`,
:mod:`.campaign_training`; :mod:`.schema` checks every model file. Importing this package loads nothing.
"""
