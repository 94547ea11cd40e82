# Monitoring over a gear's life (docs/monitoring.md): each unit of a history store against its own
# healthy baseline - alarm at a false-alarm rate, severity, remaining life - beside the population
# classifier on the same test units.  Usage: python train.py task=monitor data=histories
name: monitor
healthy_class: healthy
output_mode: classification  # unused
class_codes: null
expected_classes: null
monitor:
  # a unit's first inspections are its healthy baseline (as in service, after running-in)
  baseline_inspections: 10
  # target alarms per healthy inspection (the threshold is set on the training units)
  false_alarm_rate: 0.01
  # referenced features of the health indicator's T^2: the most separating on the training units (Fisher)
  hi_features: 6
  # severity regressor reported as severity_*: anfis, svr, knn, rf, or auto (the best R^2 out of fold
  # on the training units, 3 folds by unit); every model's test scores are in metrics.json
  severity_model: auto
  # inputs of the ANFIS regressor (the referenced features most correlated with severity in training)
  anfis_inputs: 4
  # remaining-life estimator reported as rul_*: bayes (exponential degradation of the estimated
  # severity to 1, Bayesian update) or learned (random forest); both in metrics.json["monitor"]["rul_by_method"]
  rul_method: bayes
  # the population reference's classifier: anfis (Fisher top anfis_inputs), rf, svm or knn
  population_model: anfis
  # draws of each RUL distribution
  rul_draws: 500
