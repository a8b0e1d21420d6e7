"""The device programs' host sides: light paths, the chains (their layout, schedules and probes),
the lobe sampler, the arrival integrand, and the default device, chosen by the speed of the
chains program."""
