//! pherl-traffic: a native microscopic traffic simulator in the spirit of SUMO.
