stages:
  # audio.source and audio.test_source lie outside the repository and may not exist (then the release's
  # clips are fetched into the user cache), so DVC cannot depend on them: this cheap stage runs every
  # time and lists the files prepare reads with their sha256; prepare re-runs only when that listing changes.
  source:
    cmd: matcha source
    always_changed: true
    outs:
      - datasets/ycb_impact/source.tsv:
          cache: false

  prepare:
    cmd: matcha prepare
    deps:
      - datasets/ycb_impact/source.tsv
      - pipeline/audio
    params:
      - seed
      - audio
      - split
      - train.clip_seconds  # clips shorter than the classifier's window are refused
    outs:
      - datasets/ycb_impact/clips.parquet
      - datasets/ycb_impact/clips
      - datasets/ycb_impact/rejects.parquet

  augment:
    cmd: matcha augment
    deps:
      - datasets/ycb_impact/clips.parquet
      - datasets/ycb_impact/clips
      - pipeline/audio
    params:
      - seed
      - audio.sample_rate
      - augment
    outs:
      - datasets/ycb_impact/augmented.parquet
      - datasets/ycb_impact/augmented

  train:
    cmd: matcha train
    deps:
      - datasets/ycb_impact/clips.parquet
      - datasets/ycb_impact/clips
      - datasets/ycb_impact/augmented.parquet
      - datasets/ycb_impact/augmented
      - training
      - pipeline/audio
      - pipeline/stats.py  # the Wilson interval of the cross-validated accuracy
    params:
      - seed
      - audio.sample_rate
      - audio.materials
      - train
      - shift
    outs:
      - models/sound.pt
      - models/sound_folds.pt   # out-of-fold models over the train + val clips (calibration, demonstrations)
      - plots/sound_curves.csv   # drawn by the top-level plot "Sound classifier training curves"
    metrics:
      # cv_accuracy, cv_ci_low, cv_ci_high first; no wall-clock times (those go to the log); never a
      # test clip: the stage reads the train and val clips only (the test split: stage test-sound)
      - metrics/sound_train.json
    plots:
      - plots/sound_confusion.csv:
          template: confusion
          x: predicted
          y: actual
          title: Sound classifier confusion (cross-validation, pooled over folds and repeats)
      - plots/sound_shift.csv:
          template: bar_horizontal
          x: accuracy
          y: condition
          title: Sound classifier held-out accuracy under session shifts (CV folds)
      - plots/sound_curves.png
      - plots/sound_confusion.png
      - plots/sound_shift.png

  # the sound module's headline: the final model on the test clips (the release's 15), read here only
  test-sound:
    cmd: matcha test-sound
    deps:
      - models/sound.pt
      - datasets/ycb_impact/clips.parquet
      - datasets/ycb_impact/clips
      - training
      - pipeline/audio/manifest.py
      - pipeline/stats.py  # the Wilson interval
    params:
      - audio.sample_rate
    metrics:
      - metrics/sound.json   # test_accuracy, test_ci_low, test_ci_high, test_correct / test_clips, the paper's 14/15

  calibrate:
    cmd: matcha calibrate
    deps:
      - pipeline/world
      - pipeline/perception
      - pipeline/protocols   # every protocol's sentence model
      - pipeline/audio/manifest.py
      - training/predict.py
      - models/sound_folds.pt   # the held-out clips' classifiers: calibration never hears a test clip
      - datasets/ycb_impact/clips.parquet
      - datasets/ycb_impact/clips
    params:
      - seed
      - audio.sample_rate
      - world
      - calibrate
      - protocols
    outs:
      - models/perception.json
    plots:
      - plots/perception_readings.png

  # ---- the fine-tuned agent: demonstrations -> export -> finetune (docs/finetune.md) -------------
  demonstrations:
    cmd: matcha demonstrations --out demonstrations
    deps:
      - models/sound_folds.pt   # demonstrations knock the held-out clips, never a test clip
      - models/perception.json
      - datasets/ycb_impact/clips.parquet
      - datasets/ycb_impact/clips
      - pipeline
      - training
    params:
      - agent
      - protocols
      - world
      - generate.sound_modes
      - finetune.demo_agent
      - finetune.demo_protocols
      - finetune.demo_weight_modes
      - finetune.demo_objects
      - finetune.demo_episodes
      - finetune.demo_first_seed
      - finetune.demo_knows_sound_mode
      - finetune.demo_slip_rate
      - finetune.demo_crowded_share
    outs:
      - demonstrations:
          persist: true   # a re-run resumes, as generate does (one folder per object count and sound mode)

  export:
    cmd: >-
      matcha export demonstrations --out datasets/demonstrations --agent ${finetune.demo_agent}
      --successful-only --val-fraction ${finetune.val_fraction} --prompt ${finetune.prompt}
      --reword ${finetune.reword_share} --reword-seed ${seed} --drills ${finetune.reading_drills}
    deps:
      - demonstrations    # every sound mode's folder (the demonstrations outs) lies inside it
      - pipeline/export   # surface_forms.yaml included
      - pipeline/agent/prompts
    params:
      - seed
      - finetune.demo_agent
      - finetune.val_fraction
      - finetune.prompt
      - finetune.reword_share
      - finetune.reading_drills
    outs:
      - datasets/demonstrations

  finetune:
    cmd: matcha finetune datasets/demonstrations --out models/agent
    deps:
      - datasets/demonstrations
      - finetune
      - pipeline/agent/backends/gguf.py   # where the base model file is found
      - pipeline/agent/backends/gguf_llama.py   # how it is read (the weights trained from)
      - pipeline/agent/backends/hf_model.py
    params:
      - seed
      - finetune
    outs:
      - models/agent
    metrics:
      - metrics/finetune.json
    plots:
      - plots/finetune_loss.csv:
          template: linear
          x: step
          y: train_loss
          title: Fine-tune of the LLM agent (train loss per step)
      - plots/finetune_loss.png

  # ---- generate: protocol × agent × sound mode, one matrix stage per protocol --------------------
  # (generate.agents.<protocol> says which agents run under it; docs/protocols.md)
  generate-paper:
    matrix:
      agent: ${generate.agents.paper}
      sound_mode: ${generate.sound_modes}
    cmd: matcha generate --protocol paper --agent "${item.agent}" --sound-mode ${item.sound_mode} --out "episodes/paper-${item.agent}-${item.sound_mode}"
    deps:
      - models/sound.pt
      - models/perception.json
      - datasets/ycb_impact/clips.parquet
      - datasets/ycb_impact/clips
      - models/agent   # the `finetuned` agent's model; only its own settings' recordings depend on it
      - pipeline
      - training
    params:
      - agent
      - protocols
      - world
      - generate.episodes
      - generate.first_seed
    outs:
      - episodes/paper-${item.agent}-${item.sound_mode}:
          persist: true   # a re-run resumes: complete episodes made from the same inputs are kept

  generate-extended:
    matrix:
      agent: ${generate.agents.extended}
      sound_mode: ${generate.sound_modes}
    cmd: matcha generate --protocol extended --agent "${item.agent}" --sound-mode ${item.sound_mode} --out "episodes/extended-${item.agent}-${item.sound_mode}"
    deps:
      - models/sound.pt
      - models/perception.json
      - datasets/ycb_impact/clips.parquet
      - datasets/ycb_impact/clips
      - models/agent   # the `finetuned` agent's model; only its own settings' recordings depend on it
      - pipeline
      - training
    params:
      - agent
      - protocols
      - world
      - generate.episodes
      - generate.first_seed
    outs:
      - episodes/extended-${item.agent}-${item.sound_mode}:
          persist: true   # a re-run resumes: complete episodes made from the same inputs are kept

  generate-paraphrased:   # held-out wording: the extended protocol, every sentence paraphrased (never trained on)
    matrix:
      agent: ${generate.agents.paraphrased}
      sound_mode: ${generate.sound_modes}
    cmd: matcha generate --protocol paraphrased --agent "${item.agent}" --sound-mode ${item.sound_mode} --out "episodes/paraphrased-${item.agent}-${item.sound_mode}"
    deps:
      - models/sound.pt
      - models/perception.json
      - datasets/ycb_impact/clips.parquet
      - datasets/ycb_impact/clips
      - models/agent   # the `finetuned` agent's model; only its own settings' recordings depend on it
      - ${protocols.paraphrased.table}   # the wording (the shipped one lies inside pipeline as well)
      - pipeline
      - training
    params:
      - agent
      - protocols
      - world
      - generate.episodes
      - generate.first_seed
    outs:
      - episodes/paraphrased-${item.agent}-${item.sound_mode}:
          persist: true   # a re-run resumes: complete episodes made from the same inputs are kept

  index:
    cmd: matcha index episodes --out index/episodes.parquet --turns index/turns.parquet
    deps:
      - episodes          # every setting's folder (the generate outs) lies inside it
      - pipeline/record
    outs:
      - index/episodes.parquet
      - index/turns.parquet

  evaluate:
    cmd: matcha evaluate index/episodes.parquet
    deps:
      - index/episodes.parquet
      - metrics/sound.json
      - models/perception.json   # the bits-per-action table comes from the calibration
      - models/agent   # its agent.json says how the `finetuned` rows' agent was trained
      - eval
    params:
      - generate.agents
      - generate.sound_modes
      - agent.hf.model_dir
    outs:
      - reports/table.md
    metrics:
      - metrics/episodes.json
    plots:
      - plots/success.csv:
          template: bar_horizontal
          x: success_rate
          y: setting
          title: Success rate per setting (%)
      - plots/actions.csv:
          template: bar_horizontal
          x: actions
          y: setting
          title: Actions per episode (mean)
      - plots/success.png
      - plots/actions.png

plots:
  - Sound classifier training curves:   # several columns of one file: only a top-level plot can say so
      x: epoch
      y:
        plots/sound_curves.csv: [train_loss, val_loss, val_accuracy]
