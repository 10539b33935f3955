"""Units, constants and conversions used across ttpjax (docs/model.md section 1).

All model arrays use object-space spatial frequency in cy/mrad, luminance in fL,
range in km and target size in m, so that size/range is an angle in mrad.
"""

CPD_PER_CPMRAD = 17.453292519943295  # 1 cy/mrad = 1000*pi/180 cy/deg
CD_M2_PER_FL = 3.426  # 1 foot-lambert in cd/m^2 (docs/model.md section 1)
ALPHA_SQRT_HZ = 169.6  # noise-to-eye calibration alpha, sqrt(Hz) (Section 4.6)
MRAD_PER_RAD = 1000.0
MRAD_PER_DEG = CPD_PER_CPMRAD  # 1 deg = 1000*pi/180 mrad
MM_PER_CM = 10.0
UM_PER_MM = 1000.0
UM_PER_CM = 1.0e4


def cm_to_mrad(size_cm, focal_length_cm):
    """Angular subtense (mrad) of a focal-plane size (cm) behind a focal length (cm)."""
    return MRAD_PER_RAD * size_cm / focal_length_cm


def um_to_mrad(size_um, focal_length_cm):
    """Angular subtense (mrad) of a focal-plane size (um) behind a focal length (cm)."""
    return cm_to_mrad(size_um / UM_PER_CM, focal_length_cm)
