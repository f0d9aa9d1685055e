# Which action and memory setup wins on TwoBeamField-v0: the K-law gain and
# range of the reading-residual action, the readings' memory and the learning rate
# (keys of jointgym/training/configs/realistic.yml).
wrapper.res_gain: {low: 800.0, high: 8000.0, log: true}
wrapper.res_base: {low: 2.0, high: 32.0, log: true}
frame_stack: {choices: [1, 4, 8]}
learning_rate: {low: 3.0e-5, high: 1.0e-3, log: true}
