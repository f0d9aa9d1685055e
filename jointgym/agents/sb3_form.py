"""The form of the ``sb3:`` policy spec, light enough for the CLI's parser (the loader,
``jointgym.agents.sb3_zip``, imports torch and stable-baselines3)."""

#: the algorithms whose plain stable-baselines3 models ``sb3:PATH`` loads
SB3_ALGOS = ("PPO", "A2C", "SAC", "TD3", "RecurrentPPO", "TQC")
SB3_FORM = (f"sb3:PATH[,algo={'|'.join(SB3_ALGOS)}][,vecnormalize=FILE.npz]"
            "[,action=KIND,res_base=..,res_gain=..,repeat=..]")
