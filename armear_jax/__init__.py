"""armear_jax: a differentiable array-geometry toolkit for robot audition in JAX.

One layout everywhere (letters double as einsum subscripts):

=====================  ======================  =========
signal                 ``[C, N]``              float32
STFT                   ``[C, F, T]``           complex64
per-channel masks      ``[C, F, T]``           float32 in [0, 1]
pooled mask (SSL)      ``[F, T]``              float32
SCM                    ``[F, C, C]``           complex64 (online: ``[T, F, C, C]``)
beamformer weights     ``[F, C]``              complex64
beamformer output      ``[F, T]`` -> ``[N]``
direction grid         ``[G, 3]``              unit vectors; SRP map ``[T, G]``
mic positions          ``[C, 3]``              metres, robot base frame
=====================  ======================  =========

Functions take one example; batch with `jax.vmap`. Mics are 1-based in text (mic 16 is
the reference) and 0-based in code (index 15).
"""

from armear_jax.beamforming import (
    BEAMFORMERS as BEAMFORMERS,
    beamformer_weights as beamformer_weights,
    gev_weights_per_reference as gev_weights_per_reference,
    mwf_weights_per_reference as mwf_weights_per_reference,
    LOADING as LOADING,
    REFERENCE_MIC as REFERENCE_MIC,
    apply_weights as apply_weights,
    mvdr_weights as mvdr_weights,
    output_snr as output_snr,
    select_reference as select_reference,
    mvdr_weights_per_reference as mvdr_weights_per_reference,
    predicted_distortion as predicted_distortion,
    REFERENCE_CRITERIA as REFERENCE_CRITERIA,
)
from armear_jax.covariance import (
    OnlineScmState as OnlineScmState,
    spatial_covariance as spatial_covariance,
    masked_scms as masked_scms,
    online_scm_init as online_scm_init,
    online_scm_update as online_scm_update,
    online_scms as online_scms,
)
from armear_jax.grids import (
    angular_error as angular_error,
    azimuth as azimuth,
    azimuth_error as azimuth_error,
    azimuth_ring as azimuth_ring,
    elevation as elevation,
    icosphere as icosphere,
    unit_vector as unit_vector,
    wrap_angle as wrap_angle,
    wrap_degrees as wrap_degrees,
    wrap_radians as wrap_radians,
    azimuth_error_deg as azimuth_error_deg,
)
from armear_jax.localisation import (
    LOCALISERS as LOCALISERS,
    LOCALISER_TITLES as LOCALISER_TITLES,
    gevd_music_map as gevd_music_map,
    localisation_map as localisation_map,
    SrpWeights as SrpWeights,
    frame_azimuths as frame_azimuths,
    local_grid as local_grid,
    median_azimuth as median_azimuth,
    peak_directions as peak_directions,
    srp_map as srp_map,
    srp_phat_integrated as srp_phat_integrated,
    srp_phat_map as srp_phat_map,
    srp_weights as srp_weights,
    success_rate as success_rate,
    whitened_scm as whitened_scm,
    whitened_srp_phat_map as whitened_srp_phat_map,
)
from armear_jax.masks import (
    floor_mask as floor_mask,
    ideal_ratio_mask as ideal_ratio_mask,
    pool_masks as pool_masks,
)
from armear_jax.mask_net import (
    MASK_NET_CONFIGS as MASK_NET_CONFIGS,
    REFERENCE_RMS as REFERENCE_RMS,
    MaskNet as MaskNet,
    MaskNetConfig as MaskNetConfig,
    StreamState as StreamState,
    init_mask_net as init_mask_net,
    load_mask_net as load_mask_net,
    log_magnitude as log_magnitude,
    lstm_layers as lstm_layers,
    normalise_level as normalise_level,
    predict_masks as predict_masks,
    save_mask_net as save_mask_net,
    stream_init as stream_init,
    stream_update as stream_update,
)
from armear_jax.metrics import (
    normalise_text as normalise_text,
    si_sdr as si_sdr,
    si_sdr_improvement as si_sdr_improvement,
    weighted_mean as weighted_mean,
    word_error_rate as word_error_rate,
)
from armear_jax.numerics import (
    abs_sq as abs_sq,
    diagonal_load as diagonal_load,
    hermitian_part as hermitian_part,
    phase_normalise as phase_normalise,
    principal_generalised_eigenvector as principal_generalised_eigenvector,
    safe_abs as safe_abs,
    safe_divide as safe_divide,
    segment_closest_parameters as segment_closest_parameters,
    segment_distance as segment_distance,
    safe_norm as safe_norm,
    safe_sqrt as safe_sqrt,
    solve_hermitian_pd as solve_hermitian_pd,
)
from armear_jax.steering import (
    SPEED_OF_SOUND as SPEED_OF_SOUND,
    far_field_delays as far_field_delays,
    far_field_steering as far_field_steering,
    mic_pairs as mic_pairs,
)
from armear_jax.stft import (
    SAMPLE_RATE as SAMPLE_RATE,
    StftConfig as StftConfig,
    bin_frequencies as bin_frequencies,
    istft as istft,
    num_frames as num_frames,
    sqrt_hann as sqrt_hann,
    stft as stft,
)
from armear_jax.synthetic import (
    SUBARRAYS as SUBARRAYS,
    example_array as example_array,
    example_recording as example_recording,
    example_scms as example_scms,
    fractional_delay as fractional_delay,
    plane_wave as plane_wave,
    point_source as point_source,
    speech_like as speech_like,
)

__version__ = "0.1.0"
