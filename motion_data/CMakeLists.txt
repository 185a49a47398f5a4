# motion_data: reference motions (MotionClip, MotionDataset) and their HDF5 files (docs/motion_format.md).
add_library(mimicpool_motion_io motion_clip.cc motion_dataset.cc dataset_checksum.cc h5_io.cc)
target_include_directories(mimicpool_motion_io SYSTEM PUBLIC ${HDF5_C_INCLUDE_DIRS})
target_link_libraries(mimicpool_motion_io
  PUBLIC mimicpool_common ${HDF5_C_LIBRARIES}
  PRIVATE mimicpool_warnings)

# (more motion_data targets are added below by other work)

# motion_data: kinematics, the motion library, import, checks, the generated default dataset, BVH retargeting.
add_library(mimicpool_motion
  motion_kinematics.cc
  motion_library.cc
  library_store.cc
  body_chain.cc
  segment_sampler.cc
  g1_csv.cc
  motion_check.cc
  motion_synth.cc
  synth/synth_context.cc
  synth/leg_solver.cc
  synth/upper_body_kinds.cc
  synth/gait_kinds.cc
  clean_report.cc
  clip_lookup.cc
  split_rule.cc
  motion_concat.cc
  retarget/bvh.cc
  retarget/skeleton_map.cc
  retarget/body_ik.cc
  retarget/foot_contacts.cc
  retarget/retargeter.cc
  retarget/retarget_solve.cc
  amo/amo_dataset.cc
  amo/amo_dataset_build.cc
  amo/amo_sampler.cc
  amo/double_support.cc
  amo/double_support_bench.cc)
target_link_libraries(mimicpool_motion PUBLIC mimicpool_motion_io mimicpool_robot
  PRIVATE nlohmann_json::nlohmann_json mimicpool_warnings)
