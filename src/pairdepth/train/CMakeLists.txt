# Training (LibTorch): the UNet trainer, out-of-fold stacking, the temporal model L and the stages.
pairdepth_add_library(NAME train SRCS trainer.cc stacking.cc temporal_trainer.cc stages.cc
  DEPS pairdepth_nn pairdepth_dataset_torch pairdepth_dataset pairdepth_filters pairdepth_io pairdepth_util torch)

pairdepth_add_test(FOLDER train NAME trainer_test SRCS trainer_test.cc DEPS pairdepth_train pairdepth_sim LABELS slow)
pairdepth_add_test(FOLDER train NAME stacking_test SRCS stacking_test.cc DEPS pairdepth_train pairdepth_sim LABELS slow)
pairdepth_add_test(FOLDER train NAME temporal_trainer_test SRCS temporal_trainer_test.cc DEPS pairdepth_train pairdepth_infer pairdepth_sim LABELS slow)
