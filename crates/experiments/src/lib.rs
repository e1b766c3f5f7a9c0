//! pherl-experiments: baselines, the evaluation protocol, metrics, tables, plots and
//! reports of thesis chapter 6.
