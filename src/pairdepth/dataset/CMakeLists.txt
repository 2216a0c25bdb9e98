pairdepth_add_library(NAME dataset
  SRCS masks.cc folds.cc ground_truth.cc manifest.cc builder.cc merge.cc target_accuracy.cc lq_view.cc
       mask_settings.cc depth_correction.cc
  DEPS pairdepth_alignment pairdepth_warp pairdepth_io pairdepth_geometry pairdepth_util
       opencv_core opencv_imgproc opencv_imgcodecs)

pairdepth_add_test(FOLDER dataset NAME masks_test SRCS masks_test.cc DEPS pairdepth_dataset)
pairdepth_add_test(FOLDER dataset NAME folds_test SRCS folds_test.cc DEPS pairdepth_dataset)
pairdepth_add_test(FOLDER dataset NAME depth_correction_test SRCS depth_correction_test.cc DEPS pairdepth_dataset)
pairdepth_add_test(FOLDER dataset NAME builder_test SRCS builder_test.cc DEPS pairdepth_dataset pairdepth_sim)
pairdepth_add_test(FOLDER dataset NAME merge_test SRCS merge_test.cc DEPS pairdepth_dataset pairdepth_sim)
pairdepth_add_test(FOLDER dataset NAME ground_truth_test SRCS ground_truth_test.cc DEPS pairdepth_dataset pairdepth_sim)

# The dataset as tensors for the trainer: the one part of dataset/ that links LibTorch.
pairdepth_add_library(NAME dataset_torch SRCS torch_dataset.cc DEPS pairdepth_dataset torch)
