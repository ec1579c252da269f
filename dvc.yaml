stages:
  prepare:
    cmd: matcha prepare
    deps:
      - ${audio.source}
      - pipeline/audio
    params:
      - seed
      - audio
      - split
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
    params:
      - seed
      - audio.sample_rate
      - train
    outs:
      - models/sound.pt
    metrics:
      - metrics/sound.json
    plots:
      - plots/sound_curves.csv:
          x: epoch
          y: [train_loss, val_loss, val_accuracy]
          title: Sound classifier training curves
      - plots/sound_confusion.csv:
          template: confusion
          x: predicted
          y: actual
          title: Sound classifier confusion (test split)
