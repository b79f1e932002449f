"""Studies: many independent runs (Monte Carlo, gain sweeps, the uncertainty suite) on one
executor (:mod:`flight.study.executor`), seeded by run index (:mod:`flight.study.seeds`),
journalled as they finish (:mod:`flight.study.journal`)."""
