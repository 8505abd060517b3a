# torchrl Collector over the batched MotorEnv; batches are [env.num_envs, frames_per_batch / env.num_envs].
total_frames: ${motor.total_frames}  # training length in motor-steps (frames), all envs together (conf/motor/*.yaml)
frames_per_batch: 1280     # frames per collected batch (a multiple of env.num_envs)
updates_per_batch: 40      # gradient updates after each batch (updates per frame = this / frames_per_batch)
warmup_transitions: 2000   # no updates until the replay buffer holds this many transitions
init_random_frames: 0      # frames collected with uniformly random actions before the policy acts
