# Time-domain indicators and Fisher feature selection (docs/features.md).
# Keep the top k channel x indicator candidates of the Fisher ranking fitted on the training split.
k: 3
# pairwise = paper Eq. 48 summed over class pairs i<j; fisher_score = between/within scatter.
criterion: pairwise
# Redundancy guard of the selection (docs/features.md "Redundant candidates"): correlation = walking
# down the Fisher ranking, skip a candidate whose |Pearson r| with an already selected feature on
# the training split exceeds max_correlation (std and rms of a zero-mean signal: r = 0.99999);
# fisher_ranking.csv says which were skipped and why.  within_class = the same on the pooled
# within-class correlation (residuals about the class means: separators of tight classes are kept).
# none = the paper's plain top k (data=simulated_ideal sets it).
redundancy: correlation
max_correlation: 0.95
# Scaling of the selected features, fitted on the training split and stored in every checkpoint
# (gearnet.features.standardize.FeatureScaler; docs/evaluation.md gives the evidence for the default;
# untuned models testing beyond the training range, e.g. train_low_test_high, do better with robust):
# standard (z-score) | robust (median / IQR) | quantile (empirical CDF, then z) | log (log of the
# amplitude indicators std, rms, sr, s_alpha, then z).
scaling: quantile
# Explicit list overriding k, e.g. [rms, crest_factor, sr] or ["a1:rms"]; null = use k.
names: null
# Channels whose indicators are candidates (names from the store); null = all.
channels: null
# Indicator variants (gearnet.features.IndicatorSettings).
variants:
  entropy: energy        # energy | histogram | wentropy
  entropy_bins: 64       # histogram entropy only
  std_ddof: 1            # 1 (MATLAB std) or 0
  bias_corrected: false  # skewness/kurtosis sample-size correction (scipy bias=False)
  kurtosis_excess: false # false: Gaussian kurtosis = 3
  eop: kurtosis          # kurtosis (of the TKEO) | mean (mean TKEO)
  peak: abs              # abs: max|x| | max: max x (crest, clearance, impulse factors)
# Segments with NaN/inf: raise (error naming store, segment, channel) | drop (log the count).
on_invalid: raise
# Keep computed split features in memory (keyed on store file, variants and indices).
cache: true
# Segments read from the store and computed per batch (one indicator path: no backend to choose).
batch_size: 256
# Feature set (docs/features.md): paper = the 13 indicators (the paper's pipeline, default),
# gear = the 8 TSA gear metrics (FM0, FM4, NA4, NB4, M6A, M8A, ER, SLF), all = the 13 then the 8,
# orders = the 8 dimensionless order ratios of the TSA (log shaft orders 1-3 and log first sidebands
# of mesh harmonics 1-3, each over its mesh amplitude; NA4, FM4; docs/features.md "Order ratios").
# gear/all/orders need the sampling rate and the shaft speed of each segment: the store's speed_rpm
# (simulated data), data.shaft_hz (recordings), or the spectrum estimate below.
set: paper
# Angle-domain settings of the gear metrics (gearnet.features.GearSettings).
gear:
  teeth: 19               # teeth of the monitored gear on that shaft (19: the simulated pinion)
  samples_per_rev: 2048   # angle samples per revolution of the TSA; >= fs / shaft_hz (1280 at 1200 rpm), else refused
  # windows with fewer whole revolutions are refused.  1: the paper's 0.1 s segments hold 1.96-2.04
  # revolutions at 1200 rpm +- 2 % (the TSA then averages 1 or 2); longer segments (>= 10
  # revolutions, data.segment_s=0.5) are what a TSA is made for (docs/features.md)
  min_revolutions: 1
  shaft_harmonics: 2      # shaft orders 1..n counted as regular (removed from the residual)
  sidebands: 1            # sideband orders +-1..+-n about each mesh harmonic removed from the difference signal
  envelope_half_band: null  # NB4 band about the mesh order, +- orders; null = floor((teeth - 1) / 2)
# Tachometer TSA: where the store has tachometer pulses (simulated stores; recordings imported with
# --tacho-column), each revolution is resampled between its pulses (MATLAB tsa(x, fs, tPulse));
# false: use the speed (data.shaft_hz, the store's speed, or the estimate below).  metrics.json
# says which was used (speed_source).
tacho: true
# Shaft speed from the spectrum when neither the store nor data.shaft_hz gives one
# (per recording: the mesh harmonics teeth x f summed over a grid of f in [min_hz, max_hz]).
speed_estimate:
  enabled: false
  min_hz: null
  max_hz: null
  n_harmonics: 3
  channel: 0
