//! The contract's sizes are the libraries' sizes.

#[test]
fn sizes_match_the_libraries() {
    assert_eq!(msgs::FRAME_WIDTH, world::layout::CAMERA_WIDTH as usize);
    assert_eq!(msgs::FRAME_HEIGHT, world::layout::CAMERA_HEIGHT as usize);
    let grid = vision::HeightmapGrid::pile();
    assert_eq!(msgs::HEIGHTMAP_CELLS, grid.rows * grid.cols);
    assert_eq!(msgs::PHI_LEN, models::PHI_TOKENS * models::PHI_DIM);
    assert!(msgs::MAX_POSES >= models::sampler::SamplerConfig::default().samples);
    assert!(msgs::MAX_GRASPS >= grasp::GraspParams::default().count);
}
