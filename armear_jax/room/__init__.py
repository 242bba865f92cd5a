"""The room: shoebox image-source acoustics in JAX, noise fields, industrial noises and scenes.

Positions are metres in the robot base frame; transfer functions ``[F, C]``, impulse
responses ``[C, L]``, rendered signals ``[C, N]``.
"""

from armear_jax.room.directivity import CARDIOID as CARDIOID
from armear_jax.room.directivity import LOUDSPEAKER as LOUDSPEAKER
from armear_jax.room.directivity import OMNI as OMNI
from armear_jax.room.directivity import SHOTGUN as SHOTGUN
from armear_jax.room.directivity import SUPERCARDIOID as SUPERCARDIOID
from armear_jax.room.directivity import Directivity as Directivity
from armear_jax.room.fields import diffuse_coherence as diffuse_coherence
from armear_jax.room.fields import diffuse_noise as diffuse_noise
from armear_jax.room.fields import position_from_doa as position_from_doa
from armear_jax.room.propagation import HIGHPASS_HZ as HIGHPASS_HZ
from armear_jax.room.propagation import highpass_response as highpass_response
from armear_jax.room.propagation import Paths as Paths
from armear_jax.room.propagation import check_geometry as check_geometry
from armear_jax.room.scattering import Scatterers as Scatterers
from armear_jax.room.scattering import scattering_factor as scattering_factor
from armear_jax.room.scattering import sphere_scattering as sphere_scattering
from armear_jax.room.propagation import band_partition as band_partition
from armear_jax.room.propagation import convolve as convolve
from armear_jax.room.propagation import image_paths as image_paths
from armear_jax.room.propagation import room_impulse_response as room_impulse_response
from armear_jax.room.propagation import tail_energy as tail_energy
from armear_jax.room.propagation import transfer_function as transfer_function
from armear_jax.room.shoebox import OCTAVE_BANDS as OCTAVE_BANDS
from armear_jax.room.shoebox import Room as Room
from armear_jax.room.shoebox import absorption_from_rt60 as absorption_from_rt60
from armear_jax.room.shoebox import image_indices as image_indices
from armear_jax.room.shoebox import complete_radius as complete_radius
from armear_jax.room.shoebox import image_positions as image_positions
from armear_jax.room.shoebox import image_reflection_gains as image_reflection_gains
from armear_jax.room.shoebox import rt60_of as rt60_of
from armear_jax.room.shoebox import shoebox as shoebox
from armear_jax.room.industrial import NOISE_TYPES as NOISE_TYPES
from armear_jax.room.industrial import industrial_noise as industrial_noise
from armear_jax.room.industrial import spectral_centroid as spectral_centroid
from armear_jax.room.industrial import spectral_flatness as spectral_flatness
from armear_jax.room.scenes import ArmDevice as ArmDevice
from armear_jax.room.scenes import FixedArray as FixedArray
from armear_jax.room.scenes import NoiseSource as NoiseSource
from armear_jax.room.scenes import Rendered as Rendered
from armear_jax.room.scenes import Scene as Scene
from armear_jax.room.scenes import ShotgunMic as ShotgunMic
from armear_jax.room.scenes import Talker as Talker
from armear_jax.room.scenes import TestCase as TestCase
from armear_jax.room.scenes import case_scene as case_scene
from armear_jax.room.scenes import arm_scatterers as arm_scatterers
from armear_jax.room.scenes import device_geometry as device_geometry
from armear_jax.room.scenes import device_unit as device_unit
from armear_jax.room.scenes import dry_noise as dry_noise
from armear_jax.room.scenes import dry_speech as dry_speech
from armear_jax.room.scenes import record as record
from armear_jax.room.scenes import ego_noise_image as ego_noise_image
from armear_jax.room.scenes import enhancement_grid as enhancement_grid
from armear_jax.room.scenes import noise_gain as noise_gain
from armear_jax.room.scenes import overall_grid as overall_grid
from armear_jax.room.scenes import render as render
from armear_jax.room.scenes import render_images as render_images
from armear_jax.room.scenes import square_array as square_array
from armear_jax.room.scenes import ssl_grid as ssl_grid
from armear_jax.room.realism import IDEAL as IDEAL
from armear_jax.room.realism import LAB as LAB
from armear_jax.room.realism import Realism as Realism
from armear_jax.room.realism import realism_preset as realism_preset
