# How a run is evaluated (docs/evaluation.md).
# Outer repeats: R grouped train/test splits drawn with seeds seed, seed+1, ..., seed+R-1, each
# with its own Fisher ranking, scaling, tuning (model.tune) and model. metrics.json keeps every
# repeat under `repeats` and their mean, std and Student-t CI under `summary`. Repeat 0 is the
# run's checkpoint. Load protocols (leave_loads_out, train_low_test_high) fix the test set, so
# their repeats differ only in the validation carve-out, the tuning folds and the model seed.
repeats: 1
ci_level: 0.95
# Inner cross-validation of model.tune=true: GroupKFold by run_id on the training split only.
tune_folds: 3
# Score the inner CV maximises (a scikit-learn scorer name); balanced accuracy does not reward
# predicting the majority class of an imbalanced task (detection is 1 healthy : 5 faulty).
tune_scoring: balanced_accuracy
