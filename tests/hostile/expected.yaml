# The hostile-input corpus: per scenario file, the exit code of `dpctl validate` and `dpctl run`
# and fragments its error message must hold (never a traceback, never a secret).
event_tolerance_1e-20:
  exit: 2
  message:
  - simulation.event_tolerance_s
  - below 1e-12 * dt_s
duration_1e5:
  exit: 2
  message:
  - simulation.log_rate_hz
  - 1760 MB
  - max_log_mb = 500
duration_1e6_dt_0002:
  exit: 2
  message:
  - max_log_mb
steps_over_max:
  exit: 2
  message:
  - simulation.dt_s
  - 1e+10 steps exceeds simulation.max_steps
max_events_1e9:
  exit: 2
  message:
  - simulation.max_events_per_s
  - must be <= 100000 (got 1000000000)
max_events_2pow63:
  exit: 2
  message:
  - simulation.max_events_per_s
  - must be <= 100000
max_events_1e18_unquoted:
  exit: 2
  message:
  - must be <= 100000
max_events_fraction:
  exit: 2
  message:
  - must be a whole number
gauss_markov_sample_1e-7:
  exit: 2
  message:
  - current.variation.gauss_markov.sample_s
  - max_current_samples
gauss_markov_sample_5e-324:
  exit: 2
  message:
  - max_current_samples
hold_1e-12:
  exit: 2
  message:
  - current.variation.hold_s
  - max_current_samples
hold_5e-324:
  exit: 2
  message:
  - current.variation.hold_s
  - max_current_samples
log_rate_5e-324:
  exit: 2
  message:
  - simulation.log_rate_hz
  - must be >= 1e-06
log_rate_nan:
  exit: 2
  message:
  - simulation.log_rate_hz
  - must be a finite number
half_width_1e308:
  exit: 2
  message:
  - current.variation.half_width_deg
  - must be <= 180
m23_1e308:
  exit: 2
  message:
  - vehicle.m23
  - singular or indefinite
m22_tiny:
  exit: 2
  message:
  - vehicle.m23
  - singular or indefinite
dt_5e-324:
  exit: 2
  message:
  - simulation.dt_s
  - must be >= 1e-9
name_300_chars:
  exit: 2
  message:
  - name
  - 300 characters long; at most 120
name_leading_dot:
  exit: 2
  message:
  - name
  - must not start with '.'
name_newline:
  exit: 2
  message:
  - name
  - holds '\n'
name_path:
  exit: 2
  message:
  - name
  - holds '/'
name_absolute:
  exit: 2
  message:
  - name
  - holds '/'
schedule_dev_zero:
  exit: 2
  message:
  - current.variation.schedule.file
  - is a device; a schedule CSV must be a regular file
schedule_secret_row:
  exit: 2
  message:
  - current.variation.schedule.file
  - expected 3 columns
  - got 4
schedule_too_many_rows:
  exit: 2
  message:
  - more than simulation.max_current_samples = 10 rows
not_a_scenario:
  exit: 2
  message:
  - not a dpctl scenario
nesting_600:
  exit: 2
  message:
  - nested more than 64 levels deep
max_events_times_duration:
  exit: 2
  message:
  - simulation.max_events_per_s
  - located events at most, more than simulation.max_steps
