"""Sampled output feedback, pure: the exact ZOH of the plant with its servos
(``discretize``, ``sampled_plant``), the steady-state Kalman filter and the refusal of an
unobservable suite (``kalman``), and the sampled loop's eigenvalues, noise-to-actuator RMS and
estimate covariance (``loop_analysis``); docs/estimation.md."""
