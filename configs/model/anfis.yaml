# First-order Sugeno ANFIS (gearnet.models). Paper: 2 Gaussian MFs per input, grid partition,
# hybrid learning (least squares + gradient), 200 epochs (trainer.max_epochs).
name: anfis
kind: anfis
n_mfs: 2
rules: grid                  # grid (m^n rules) | cluster (one rule per k-means cluster)
n_rules: null                # for rules=cluster
learning: hybrid             # hybrid | gradient
step_rule: matlab            # matlab (Jang's step-size rule, initial 0.01) | adam
initial_step: 0.01
lr: 0.01                     # for step_rule=adam / learning=gradient
# Relative ridge of the least-squares step (lambda_j = ridge (Phi^T Phi)_jj).  1e-2 on the evidence of
# docs/anfis.md "Rules a person can read": on the default data the same balanced accuracy as 1e-8
# (0.4071 vs 0.4075, 3 repeats) with the largest |consequent coefficient| 2.9 instead of 55, on the
# paper's setup 1.000 either way (largest |coefficient| 4.2 instead of 30); 1e-1 costs 0.012.
# Under features.scaling=standard it costs: the paper's setup, untuned diagnosis, 0.846 at 1e-8 against
# 0.642 at 1e-2 (docs/results.md block 1b); set model.ridge=1e-8 with that scaling, or tune.
ridge: 1.0e-2
batch_size: 64               # for learning=gradient (hybrid is full-batch)
# model.tune=true: grid searched by inner grouped CV on the training split (docs/evaluation.md),
# through gearnet.models.ANFISClassifier with the same epochs and output encoding; the final model
# is then trained under Lightning with the chosen values. 8 + 2 = 10 candidates.
tune: false
tune_grid:
  - rules: [grid]
    n_mfs: [2, 3]
    step_rule: [matlab, adam]
    ridge: [1.0e-3, 1.0e-1]
  - rules: [cluster]
    n_rules: [12]
    step_rule: [matlab]
    ridge: [1.0e-3, 1.0e-1]
# Class weights are not supported by this model; model.class_weight=balanced is refused.
class_weight: null
