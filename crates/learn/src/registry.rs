//! The learner registry's macro, `learners!`: invoked once, in [`crate::config`], with
//! [`LearnConfig`](crate::LearnConfig)'s shared fields and one line per learner, it
//! generates [`Algorithm`](crate::Algorithm), `LearnConfig` with one section per learner,
//! and every dispatch from an algorithm to its
//! [`LearnerSection`](crate::learner::LearnerSection): [`new_learner`](crate::new_learner),
//! the actor's form for policy files, section checks, the scheduler's cost and the
//! training banner's stop rule. It is the only place the shared code (training loop,
//! checkpoints, policy files) branches on the algorithm.

/// `learners! { <LearnConfig's shared fields, each `= default`> registered { <one line per
/// learner> } }`; a learner's line is `Variant(section: SectionConfig) = "name", "LABEL",`
/// (YAML `algorithm: name`, the `name:` section, the report's `LABEL-PERL` columns).
macro_rules! learners {
    (
        $(#[$smeta:meta])*
        pub struct LearnConfig {
            $(#[$ameta:meta])*
            pub algorithm: Algorithm,
            $( $(#[$fmeta:meta])* pub $field:ident: $fty:ty = $default:expr, )*
        }
        registered {
            $( $(#[$doc:meta])* $variant:ident($section:ident: $cfg:ty) = $name:literal, $label:literal, )*
        }
    ) => {
        /// Which learner trains the shared policy (`algorithm:`), one variant per
        /// registered learner.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, ::serde::Serialize, ::serde::Deserialize)]
        pub enum Algorithm {
            $( $(#[$doc])* #[serde(rename = $name)] $variant, )*
        }

        impl Algorithm {
            /// Every registered learner, in registration order.
            pub const ALL: &'static [Algorithm] = &[$(Algorithm::$variant),*];

            /// The YAML name (`algorithm: ppo`), also its section's key.
            pub fn name(self) -> &'static str {
                match self { $(Algorithm::$variant => $name,)* }
            }

            /// The report's label (`PPO` in the column `PPO-PERL`).
            pub fn label(self) -> &'static str {
                match self { $(Algorithm::$variant => $label,)* }
            }

            /// Every registered name, as errors list them: `ppo | td3`.
            pub fn names() -> String {
                Algorithm::ALL.iter().map(|a| a.name()).collect::<Vec<_>>().join(" | ")
            }

            /// The output activation of the actor and how its outputs choose an action.
            pub(crate) fn actor_form(self) -> ($crate::nn::Activation, $crate::policy::ActionRule) {
                match self {
                    $(Algorithm::$variant => <$cfg as $crate::learner::LearnerSection>::actor_form(),)*
                }
            }
        }

        $(#[$smeta])*
        pub struct LearnConfig {
            $(#[$ameta])*
            pub algorithm: Algorithm,
            $( $(#[$fmeta])* pub $field: $fty, )*
            $(
                #[doc = concat!("The `", $name, "` section (checked whichever learner is selected).")]
                #[serde(default)]
                pub $section: $cfg,
            )*
        }

        impl LearnConfig {
            /// Thesis defaults for `algorithm`.
            pub fn new(algorithm: Algorithm) -> Self {
                LearnConfig {
                    algorithm,
                    $($field: $default,)*
                    $($section: <$cfg>::default(),)*
                }
            }

            /// Checks `algorithm`'s section (the selected one or another).
            pub fn validate_section(&self, algorithm: Algorithm) -> Result<(), $crate::ConfigError> {
                match algorithm {
                    $(Algorithm::$variant => $crate::learner::LearnerSection::validate(&self.$section),)*
                }
            }

            /// Hidden widths and activation of the selected learner's actor.
            pub(crate) fn actor_hidden(&self) -> (Vec<usize>, $crate::nn::Activation) {
                match self.algorithm {
                    $(Algorithm::$variant => $crate::learner::LearnerSection::actor_hidden(&self.$section),)*
                }
            }

            /// Relative cost of one agent-step of the selected learner, in units of PPO's
            /// ([`LearnerSection::cost_per_agent_step`](crate::learner::LearnerSection::cost_per_agent_step)).
            pub fn cost_per_agent_step(&self) -> u64 {
                match self.algorithm {
                    $(Algorithm::$variant => $crate::learner::LearnerSection::cost_per_agent_step(&self.$section),)*
                }
            }

            /// Where the selected learner stops relative to `total_steps`, as a sentence.
            pub fn stop_rule(&self) -> String {
                match self.algorithm {
                    $(Algorithm::$variant => $crate::learner::LearnerSection::stop_rule(&self.$section),)*
                }
            }
        }

        /// A fresh learner of `cfg.algorithm` for `spec`, initialised from `rng`.
        pub fn new_learner<E: ::pherl_env_api::MultiAgentEnv>(
            spec: &::pherl_env_api::EnvSpec,
            cfg: &LearnConfig,
            rng: &mut ::rand_chacha::ChaCha8Rng,
        ) -> Box<dyn $crate::learner::Learner<E>> {
            let ctx = cfg.context();
            match cfg.algorithm {
                $(Algorithm::$variant => $crate::learner::LearnerSection::new_learner(&cfg.$section, spec, &ctx, rng),)*
            }
        }
    };
}

pub(crate) use learners;
