# Detection: healthy vs all faults merged (the paper's 2 = healthy, 10 = faulty codes).
name: detection
healthy_class: healthy       # this class of the data is "healthy"; every other class is "faulty"
output_mode: regression      # the paper's faithful ANFIS setup: regress the code, round to nearest
class_codes: [2, 10]
expected_classes: null
