<?xml version="1.0" encoding="UTF-8"?>
<!-- Hand-written CDM 2.0 test message for the rmm reader (not a real event) -->
<cdm xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" id="CCSDS_CDM_VERS" version="2.0">
  <header>
    <COMMENT>CDM 2.0 keys: HBR, CONJUNCTION_ID, max Pc, XYZ covariance, user-defined</COMMENT>
    <CREATION_DATE>2026-348T12:00:00.5Z</CREATION_DATE>
    <ORIGINATOR>RMM-TEST</ORIGINATOR>
    <MESSAGE_FOR/>
    <MESSAGE_ID>RMM_TEST_0002</MESSAGE_ID>
    <CLASSIFICATION>UNCLASSIFIED</CLASSIFICATION>
  </header>
  <body>
    <relativeMetadataData>
      <COMMENT>HBR = 0.012 [km]</COMMENT>
      <CONJUNCTION_ID>EVT-2026-0042</CONJUNCTION_ID>
      <TCA>2026-12-16T03:04:05.1234567Z</TCA>
      <MISS_DISTANCE units="km">0.111803</MISS_DISTANCE>
      <MAHALANOBIS_DISTANCE>1.7</MAHALANOBIS_DISTANCE>
      <RELATIVE_SPEED units="m/s">12509.596</RELATIVE_SPEED>
      <relativeStateVector>
        <RELATIVE_POSITION_R units="m">100.0</RELATIVE_POSITION_R>
        <RELATIVE_POSITION_T units="">0.0</RELATIVE_POSITION_T>
        <RELATIVE_POSITION_N>50.0</RELATIVE_POSITION_N>
        <RELATIVE_VELOCITY_R units="m/s">0.0</RELATIVE_VELOCITY_R>
        <RELATIVE_VELOCITY_T units="m/s">-10500.0</RELATIVE_VELOCITY_T>
        <RELATIVE_VELOCITY_N units="m/s">6800.0</RELATIVE_VELOCITY_N>
      </relativeStateVector>
      <APPROACH_ANGLE units="deg">123.4</APPROACH_ANGLE>
      <SCREEN_TYPE>PC</SCREEN_TYPE>
      <SCREEN_PC_THRESHOLD>1e-7</SCREEN_PC_THRESHOLD>
      <COLLISION_PROBABILITY>1.234e-05</COLLISION_PROBABILITY>
      <COLLISION_PROBABILITY_METHOD>FOSTER-1992</COLLISION_PROBABILITY_METHOD>
      <COLLISION_MAX_PROBABILITY>3.1e-4</COLLISION_MAX_PROBABILITY>
      <COLLISION_MAX_PC_METHOD>ALFANO-2005</COLLISION_MAX_PC_METHOD>
      <PREVIOUS_MESSAGE_ID>RMM_TEST_0001</PREVIOUS_MESSAGE_ID>
    </relativeMetadataData>
    <segment>
      <metadata>
        <COMMENT>primary</COMMENT>
        <OBJECT>OBJECT1</OBJECT>
        <OBJECT_DESIGNATOR>99001</OBJECT_DESIGNATOR>
        <CATALOG_NAME>SATCAT</CATALOG_NAME>
        <OBJECT_NAME>TESTSAT-1 &amp; CO</OBJECT_NAME>
        <INTERNATIONAL_DESIGNATOR>2026-001A</INTERNATIONAL_DESIGNATOR>
        <OBJECT_TYPE>PAYLOAD</OBJECT_TYPE>
        <OPERATOR_EMAIL></OPERATOR_EMAIL>
        <EPHEMERIS_NAME>NONE</EPHEMERIS_NAME>
        <COVARIANCE_METHOD>CALCULATED</COVARIANCE_METHOD>
        <MANEUVERABLE>YES</MANEUVERABLE>
        <REF_FRAME>ITRF</REF_FRAME>
        <ALT_COV_TYPE>XYZ</ALT_COV_TYPE>
        <ALT_COV_REF_FRAME>EME2000</ALT_COV_REF_FRAME>
      </metadata>
      <data>
        <odParameters>
          <OD_EPOCH>2026-12-14T10:00:00Z</OD_EPOCH>
          <OBS_USED>118</OBS_USED>
        </odParameters>
        <additionalParameters>
          <HBR units="m">5.0</HBR>
          <APOAPSIS_ALTITUDE units="km">640.5</APOAPSIS_ALTITUDE>
          <PERIAPSIS_ALTITUDE units="km">610.25</PERIAPSIS_ALTITUDE>
          <INCLINATION units="deg">97.8</INCLINATION>
          <MASS units="kg">450</MASS>
        </additionalParameters>
        <stateVector>
          <X units="km">7000.0</X>
          <Y units="km">0.0</Y>
          <Z units="km">0.0</Z>
          <X_DOT units="km/s">0.0</X_DOT>
          <Y_DOT units="km/s">7.5</Y_DOT>
          <Z_DOT units="km/s">0.0</Z_DOT>
        </stateVector>
        <covarianceMatrix>
          <CR_R units="m**2">400</CR_R>
          <CT_R units="m**2">-150</CT_R>
          <CT_T units="m**2">25000</CT_T>
          <CN_R units="m**2">10</CN_R>
          <CN_T units="m**2">-20</CN_T>
          <CN_N units="m**2">100</CN_N>
          <CRDOT_R units="m**2/s">0.12</CRDOT_R>
          <CRDOT_T units="m**2/s">-26</CRDOT_T>
          <CRDOT_N units="m**2/s">0.01</CRDOT_N>
          <CRDOT_RDOT units="m**2/s**2">0.03</CRDOT_RDOT>
          <CTDOT_R units="m**2/s">-0.38</CTDOT_R>
          <CTDOT_T units="m**2/s">0.11</CTDOT_T>
          <CTDOT_N units="m**2/s">-0.001</CTDOT_N>
          <CTDOT_RDOT units="m**2/s**2">-1.1e-4</CTDOT_RDOT>
          <CTDOT_TDOT units="m**2/s**2">4e-4</CTDOT_TDOT>
          <CNDOT_R units="m**2/s">0.002</CNDOT_R>
          <CNDOT_T units="m**2/s">-0.01</CNDOT_T>
          <CNDOT_N units="m**2/s">0.015</CNDOT_N>
          <CNDOT_RDOT units="m**2/s**2">1e-6</CNDOT_RDOT>
          <CNDOT_TDOT units="m**2/s**2">-2e-6</CNDOT_TDOT>
          <CNDOT_NDOT units="m**2/s**2">1e-4</CNDOT_NDOT>
          <CDRG_R units="m**3/kg">0.1</CDRG_R>
          <CDRG_T units="m**3/kg">-0.2</CDRG_T>
          <CDRG_N units="m**3/kg">0.0</CDRG_N>
          <CDRG_RDOT units="m**3/(kg*s)">1e-4</CDRG_RDOT>
          <CDRG_TDOT units="m**3/(kg*s)">-1e-4</CDRG_TDOT>
          <CDRG_NDOT units="m**3/(kg*s)">0</CDRG_NDOT>
          <CDRG_DRG units="m**4/kg**2">1e-3</CDRG_DRG>
        </covarianceMatrix>
        <XYZCovariance>
          <CX_X units="m**2">400</CX_X>
          <CY_X units="m**2">-150</CY_X>
          <CY_Y units="m**2">25000</CY_Y>
          <CZ_X units="m**2">10</CZ_X>
          <CZ_Y units="m**2">-20</CZ_Y>
          <CZ_Z units="m**2">100</CZ_Z>
          <CXDOT_X units="m**2/s">0.12</CXDOT_X>
          <CXDOT_Y units="m**2/s">-26</CXDOT_Y>
          <CXDOT_Z units="m**2/s">0.01</CXDOT_Z>
          <CXDOT_XDOT units="m**2/s**2">0.03</CXDOT_XDOT>
          <CYDOT_X units="m**2/s">-0.38</CYDOT_X>
          <CYDOT_Y units="m**2/s">0.11</CYDOT_Y>
          <CYDOT_Z units="m**2/s">-0.001</CYDOT_Z>
          <CYDOT_XDOT units="m**2/s**2">-1.1e-4</CYDOT_XDOT>
          <CYDOT_YDOT units="m**2/s**2">4e-4</CYDOT_YDOT>
          <CZDOT_X units="m**2/s">0.002</CZDOT_X>
          <CZDOT_Y units="m**2/s">-0.01</CZDOT_Y>
          <CZDOT_Z units="m**2/s">0.015</CZDOT_Z>
          <CZDOT_XDOT units="m**2/s**2">1e-6</CZDOT_XDOT>
          <CZDOT_YDOT units="m**2/s**2">-2e-6</CZDOT_YDOT>
          <CZDOT_ZDOT units="m**2/s**2">1e-4</CZDOT_ZDOT>
        </XYZCovariance>
        <userDefinedParameters>
          <USER_DEFINED parameter="OPS_PRIORITY">HIGH</USER_DEFINED>
        </userDefinedParameters>
      </data>
    </segment>
    <segment>
      <metadata>
        <OBJECT>OBJECT2</OBJECT>
        <OBJECT_DESIGNATOR>48123</OBJECT_DESIGNATOR>
        <CATALOG_NAME>SATCAT</CATALOG_NAME>
        <OBJECT_NAME>DEBRIS FRAGMENT</OBJECT_NAME>
        <INTERNATIONAL_DESIGNATOR>1999-025XY</INTERNATIONAL_DESIGNATOR>
        <OBJECT_TYPE>DEBRIS</OBJECT_TYPE>
        <EPHEMERIS_NAME>NONE</EPHEMERIS_NAME>
        <COVARIANCE_METHOD>DEFAULT</COVARIANCE_METHOD>
        <MANEUVERABLE>N/A</MANEUVERABLE>
        <REF_FRAME>ITRF</REF_FRAME>
      </metadata>
      <data>
        <COMMENT>no covariance for the secondary</COMMENT>
        <additionalParameters>
          <HBR units="m">1.0</HBR>
          <AREA_PC units="m**2">NaN</AREA_PC>
        </additionalParameters>
        <stateVector>
          <X units="km">7000.1</X>
          <Y units="km">0.0</Y>
          <Z units="km">0.05</Z>
          <X_DOT units="km/s">0.0</X_DOT>
          <Y_DOT units="km/s">-3.0</Y_DOT>
          <Z_DOT units="km/s">6.8</Z_DOT>
        </stateVector>
      </data>
    </segment>
  </body>
</cdm>
