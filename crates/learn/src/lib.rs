//! pherl-learn: PPO and TD3 with parameters shared by all agents, generic over
//! [`pherl_env::MultiAgentEnv`]; it knows no traffic.
