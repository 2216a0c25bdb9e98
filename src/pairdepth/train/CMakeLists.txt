# Training (LibTorch): the UNet trainer, out-of-fold stacking, the temporal model L and the stages.
pairdepth_add_library(NAME train SRCS training_options.cc training_core.cc trainer.cc stacking.cc temporal_trainer.cc stages.cc process_group.cc
  DEPS pairdepth_dataset pairdepth_metrics pairdepth_io pairdepth_util)
# LibTorch stays private to train/: its headers hold options and reports only (the networks'
# options come from nn/network_options.h), so pipeline/ and exe/ build without LibTorch headers.
target_link_libraries(pairdepth_train PRIVATE pairdepth_nn pairdepth_dataset_torch torch)

pairdepth_add_test(FOLDER train NAME training_core_test SRCS training_core_test.cc DEPS pairdepth_train pairdepth_dataset torch)
pairdepth_add_test(FOLDER train NAME trainer_test SRCS trainer_test.cc DEPS pairdepth_train pairdepth_nn pairdepth_dataset_torch pairdepth_sim LABELS slow)
pairdepth_add_test(FOLDER train NAME stacking_test SRCS stacking_test.cc DEPS pairdepth_train pairdepth_nn pairdepth_dataset_torch pairdepth_sim LABELS slow)
pairdepth_add_test(FOLDER train NAME temporal_trainer_test SRCS temporal_trainer_test.cc DEPS pairdepth_train pairdepth_infer pairdepth_nn pairdepth_sim LABELS slow)

# Data-parallel training: c10d's ProcessGroupGloo (Debian's libtorch has it; its header needs
# USE_C10D_GLOO and libgloo-dev's headers, and the link libgloo).
find_library(GLOO_LIBRARY gloo REQUIRED)
set_source_files_properties(process_group.cc PROPERTIES COMPILE_DEFINITIONS USE_C10D_GLOO)
target_link_libraries(pairdepth_train PRIVATE ${GLOO_LIBRARY})
pairdepth_add_test(FOLDER train NAME distributed_test SRCS distributed_test.cc DEPS pairdepth_train pairdepth_nn pairdepth_dataset_torch pairdepth_sim LABELS slow)
