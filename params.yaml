# Every parameter of the pipeline. `dvc repro` runs the stages of dvc.yaml with these values.
seed: 20230315

audio:
  source: ../shared/data/ycb_impact_sounds   # folder of <material>/Clip_N.wav (or <material>/{train,test}/...)
  sample_rate: 16000                          # project rate: every clip is decoded to mono float32 at this rate
  materials: [metal, glass, ceramic, plastic, fibre]   # names accepted as class folders
  skip_bad: false                             # true: log and record unreadable clips instead of failing

split:
  val_fraction: 0.15
  test_fraction: 0.25

augment:
  copies: 8               # augmented copies per train clip
  time_shift: {p: 0.5, max_s: 0.05}
  random_crop: {p: 0.5, min_fraction: 0.7}
  noise: {p: 0.5, snr_db: [10, 40]}
  gain: {p: 0.5, db: [-6, 6]}
  polarity: {p: 0.5}
  band_filter: {p: 0.3, low_hz: [50, 400], high_hz: [4000, 7900]}
  speed: {p: 0.3, factor: [0.95, 1.05]}

train:
  clip_seconds: 0.5
  n_mels: 64
  n_fft: 1024
  hop_length: 160
  epochs: 40
  batch_size: 32
  learning_rate: 0.002
  weight_decay: 0.0001
  patience: 8

calibrate:
  objects_per_material: 24

world:
  timestep: 0.002
  control_every: 5
  camera_width: 320
  camera_height: 240
  weight_noise_g: 1.0
  cylinder_fraction: 0.0   # share of objects drawn as cylinders instead of blocks

agent:
  max_rounds: 15
  max_invalid: 5
  weight_mode: adjective     # adjective | numeric
  temperature: 0.0
  max_tokens: 32
  grammar: false
  openai:
    base_url: http://127.0.0.1:8000/v1   # overridden by OPENAI_BASE_URL
    mode: completion                      # completion | chat
    timeout_s: 60
    retries: 4
  cache_dir: .cache/llm

generate:
  agents: [bayes, sound_rule, random, gguf, gguf+grammar]
  sound_modes: [distinct, indistinct]
  episodes: 50
  first_seed: 1000
  workers: 2
  executor: local          # local | ray

ray:
  address: null            # null starts a local Ray; "auto" or ray://host:port joins a cluster
  num_cpus: 2
