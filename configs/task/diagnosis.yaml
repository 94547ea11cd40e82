# Six-class diagnosis: every class of the dataset is its own class.
name: diagnosis
healthy_class: null
# ANFIS output encoding: one output per class, softmax/one-hot (see docs/anfis.md).
output_mode: classification
class_codes: null            # for output_mode=regression: codes per class (default 1..M)
# Optional check that the data holds exactly these classes (null: accept the data's classes).
expected_classes: null
