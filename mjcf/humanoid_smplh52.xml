<mujoco model="remos_humanoid">
  <compiler angle="radian"/>

  <option timestep="0.00208333" integrator="implicitfast"/>

  <worldbody>
    <geom name="ground" size="0 0 0.05" type="plane" contype="32" conaffinity="21"/>
    <light name="sun" pos="0 0 6"/>
    <body name="actor/pelvis">
      <joint name="actor/root_x" type="slide" axis="1 0 0"/>
      <joint name="actor/root_y" type="slide" axis="0 1 0"/>
      <joint name="actor/root_z" type="slide"/>
      <joint name="actor/root_yaw" armature="0.1"/>
      <joint name="actor/root_tilt_x" armature="0.1" axis="1 0 0"/>
      <joint name="actor/root_tilt_y" armature="0.1" axis="0 1 0"/>
      <geom name="actor/pelvis_left" size="0.09 0.0357137" pos="0.0377 0.0117 -0.0533" quat="0.949635 0.0928793 -0.299278 0" type="capsule" conaffinity="44" mass="4.35515"/>
      <geom name="actor/pelvis_right" size="0.09 0.0381307" pos="-0.039 0.00845 -0.0585" quat="0.955538 0.0624393 0.288182 0" type="capsule" conaffinity="44" mass="4.46512"/>
      <geom name="actor/spine1" size="0.095 0.0648768" pos="0.002 0.019 0.062" quat="0.1489 0.983419 -0.103518 0" type="capsule" conaffinity="44" mass="6.5"/>
      <body name="actor/left_hip" pos="0.058 0.018 -0.082">
        <joint name="actor/left_hip_0" range="-2.44346 0.785398" armature="0.02" axis="1 0 0" limited="true"/>
        <joint name="actor/left_hip_1" range="-0.872665 0.872665" armature="0.02" limited="true"/>
        <joint name="actor/left_hip_2" range="-1.22173 1.22173" armature="0.02" axis="0 1 0" limited="true"/>
        <geom name="actor/left_knee" size="0.065 0.194235" pos="0.0215 -0.004 -0.193" quat="0.998409 -0.0103132 -0.0554335 0" type="capsule" conaffinity="44" mass="6.66989"/>
        <body name="actor/left_knee" pos="0.043 -0.008 -0.386">
          <joint name="actor/left_knee_0" range="-0.174533 2.87979" armature="0.02" axis="1 0 0" limited="true"/>
          <joint name="actor/left_knee_1" range="-0.698132 0.698132" armature="0.02" limited="true"/>
          <joint name="actor/left_knee_2" range="-0.436332 0.436332" armature="0.02" axis="0 1 0" limited="true"/>
          <geom name="actor/left_ankle" size="0.05 0.214431" pos="-0.0075 0.0185 -0.2135" quat="0.998914 0.0431843 0.0175071 0" type="capsule" contype="2" conaffinity="12" mass="4.11607"/>
          <body name="actor/left_ankle" pos="-0.015 0.037 -0.427">
            <joint name="actor/left_ankle_0" range="-1.22173 1.22173" armature="0.02" axis="1 0 0" limited="true"/>
            <joint name="actor/left_ankle_1" range="-0.785398 0.785398" armature="0.02" axis="0 1 0" limited="true"/>
            <joint name="actor/left_ankle_2" range="-1.0472 1.0472" armature="0.02" limited="true"/>
            <geom name="actor/left_foot" size="0.04 0.106503" pos="0.0205 -0.061 -0.03" quat="0.843364 -0.509349 -0.171175 0" type="capsule" contype="2" conaffinity="12" mass="1.0443"/>
            <geom name="actor/left_foot_sole" size="0.119353 0.045 0.015" pos="0.0189072 -0.0562605 -0.065" quat="0.81196 0 0 -0.583713" type="box" contype="16" conaffinity="32" mass="0"/>
            <body name="actor/left_foot" pos="0.041 -0.122 -0.06"/>
          </body>
        </body>
      </body>
      <body name="actor/right_hip" pos="-0.06 0.013 -0.09">
        <joint name="actor/right_hip_0" range="-2.44346 0.785398" armature="0.02" axis="1 0 0" limited="true"/>
        <joint name="actor/right_hip_1" range="-0.872665 0.872665" armature="0.02" limited="true"/>
        <joint name="actor/right_hip_2" range="-1.22173 1.22173" armature="0.02" axis="0 1 0" limited="true"/>
        <geom name="actor/right_knee" size="0.065 0.192719" pos="-0.0215 0.0025 -0.1915" quat="0.998417 0.0064964 0.055869 0" type="capsule" conaffinity="44" mass="6.62733"/>
        <body name="actor/right_knee" pos="-0.043 0.005 -0.383">
          <joint name="actor/right_knee_0" range="-0.174533 2.87979" armature="0.02" axis="1 0 0" limited="true"/>
          <joint name="actor/right_knee_1" range="-0.698132 0.698132" armature="0.02" limited="true"/>
          <joint name="actor/right_knee_2" range="-0.436332 0.436332" armature="0.02" axis="0 1 0" limited="true"/>
          <geom name="actor/right_ankle" size="0.05 0.210942" pos="0.0095 0.0175 -0.21" quat="0.998883 0.041527 -0.0225432 0" type="capsule" contype="2" conaffinity="12" mass="4.0581"/>
          <body name="actor/right_ankle" pos="0.019 0.035 -0.42">
            <joint name="actor/right_ankle_0" range="-1.22173 1.22173" armature="0.02" axis="1 0 0" limited="true"/>
            <joint name="actor/right_ankle_1" range="-0.785398 0.785398" armature="0.02" axis="0 1 0" limited="true"/>
            <joint name="actor/right_ankle_2" range="-1.0472 1.0472" armature="0.02" limited="true"/>
            <geom name="actor/right_foot" size="0.04 0.111165" pos="-0.0175 -0.065 -0.031" quat="0.84211 -0.520762 0.140205 0" type="capsule" contype="2" conaffinity="12" mass="1.08086"/>
            <geom name="actor/right_foot_sole" size="0.122315 0.045 0.015" pos="-0.0162001 -0.0601719 -0.065" quat="0.608287 0 0 -0.793717" type="box" contype="16" conaffinity="32" mass="0"/>
            <body name="actor/right_foot" pos="-0.035 -0.13 -0.062"/>
          </body>
        </body>
      </body>
      <body name="actor/spine1" pos="0.004 0.038 0.124">
        <joint name="actor/spine1_0" range="-1.22173 1.22173" armature="0.02" axis="1 0 0" limited="true"/>
        <joint name="actor/spine1_1" range="-1.0472 1.0472" armature="0.02" limited="true"/>
        <joint name="actor/spine1_2" range="-1.0472 1.0472" armature="0.02" axis="0 1 0" limited="true"/>
        <geom name="actor/spine2" size="0.1 0.0703367" pos="0.002 -0.0135 0.069" quat="0.0974786 -0.984492 -0.145851 0" type="capsule" conaffinity="44" mass="7.69617"/>
        <body name="actor/spine2" pos="0.004 -0.027 0.138">
          <joint name="actor/spine2_0" range="-1.22173 1.22173" armature="0.02" axis="1 0 0" limited="true"/>
          <joint name="actor/spine2_1" range="-1.0472 1.0472" armature="0.02" limited="true"/>
          <joint name="actor/spine2_2" range="-1.0472 1.0472" armature="0.02" axis="0 1 0" limited="true"/>
          <geom name="actor/spine3" size="0.11 0.0280179" pos="0 -0.001 0.028" quat="0.0178486 -0.999841 0 0" type="capsule" conaffinity="44" mass="6.88902"/>
          <body name="actor/spine3" pos="0 -0.002 0.056">
            <joint name="actor/spine3_0" range="-1.22173 1.22173" armature="0.02" axis="1 0 0" limited="true"/>
            <joint name="actor/spine3_1" range="-1.0472 1.0472" armature="0.02" limited="true"/>
            <joint name="actor/spine3_2" range="-1.0472 1.0472" armature="0.02" axis="0 1 0" limited="true"/>
            <geom name="actor/chest_left" size="0.07 0.0706134" pos="0.036 0.0095 0.06" quat="0.274137 0.245379 -0.929859 0" type="capsule" conaffinity="44" mass="3.22822"/>
            <geom name="actor/chest_right" size="0.07 0.0727513" pos="-0.0415 0.0055 0.0595" quat="0.301782 0.125256 0.945113 0" type="capsule" conaffinity="44" mass="3.28707"/>
            <geom name="actor/neck" size="0.055 0.0752313" pos="-0.00845 0.02145 0.1378" quat="0.0827891 0.927214 0.365266 0" type="capsule" conaffinity="44" mass="1.32903"/>
            <body name="actor/neck" pos="-0.013 0.033 0.212">
              <joint name="actor/neck_0" range="-1.5708 1.5708" armature="0.02" axis="1 0 0" limited="true"/>
              <joint name="actor/neck_1" range="-1.5708 1.5708" armature="0.02" limited="true"/>
              <joint name="actor/neck_2" range="-1.5708 1.5708" armature="0.02" axis="0 1 0" limited="true"/>
              <geom name="actor/head" size="0.095 0.0666718" pos="0.0165 -0.0825 0.14685" quat="0.257212 -0.947589 -0.189518 0" type="capsule" conaffinity="44" mass="4.60675"/>
              <body name="actor/head" pos="0.01 -0.05 0.089"/>
            </body>
            <body name="actor/left_collar" pos="0.072 0.019 0.12">
              <joint name="actor/left_collar_0" range="-1.0472 1.0472" armature="0.02" axis="0 1 0" limited="true"/>
              <joint name="actor/left_collar_1" range="-1.0472 1.0472" armature="0.02" axis="1 0 0" limited="true"/>
              <joint name="actor/left_collar_2" range="-1.0472 1.0472" armature="0.02" limited="true"/>
              <geom name="actor/left_shoulder" size="0.055 0.0661721" pos="0.0615 0.0095 0.0225" quat="0.574447 0.124959 -0.808948 0" type="capsule" conaffinity="44" mass="1.18831"/>
              <body name="actor/left_shoulder" pos="0.123 0.019 0.045">
                <joint name="actor/left_shoulder_0" range="-3.10669 3.10669" armature="0.02" axis="0 1 0" limited="true"/>
                <joint name="actor/left_shoulder_1" range="-2.61799 2.61799" armature="0.02" axis="1 0 0" limited="true"/>
                <joint name="actor/left_shoulder_2" range="-3.10669 3.10669" armature="0.02" limited="true"/>
                <geom name="actor/left_elbow" size="0.045 0.128267" pos="0.1275 0.0115 -0.008" quat="0.728824 0.0615076 -0.681932 0" type="capsule" conaffinity="44" mass="1.22423"/>
                <body name="actor/left_elbow" pos="0.255 0.023 -0.016">
                  <joint name="actor/left_elbow_0" range="-2.96706 2.96706" armature="0.02" axis="0 1 0" limited="true"/>
                  <joint name="actor/left_elbow_1" range="-2.61799 2.61799" armature="0.02" axis="1 0 0" limited="true"/>
                  <joint name="actor/left_elbow_2" range="-2.96706 2.96706" armature="0.02" limited="true"/>
                  <geom name="actor/left_wrist" size="0.037 0.133091" pos="0.133 0.002 0.0045" quat="0.69505 0.0108102 -0.71888 0" type="capsule" conaffinity="44" mass="0.824975"/>
                  <body name="actor/left_wrist" pos="0.266 0.004 0.009">
                    <joint name="actor/left_wrist_0" range="-1.74533 1.74533" armature="0.02" axis="0 1 0" limited="true"/>
                    <joint name="actor/left_wrist_1" range="-1.74533 1.74533" armature="0.02" axis="1 0 0" limited="true"/>
                    <joint name="actor/left_wrist_2" range="-1.74533 1.74533" armature="0.02" limited="true"/>
                    <geom name="actor/left_palm" size="0.03 0.0475053" pos="0.0475 -0.0005 -0.0005" quat="0.710818 -0.00740354 -0.703337 0" type="capsule" conaffinity="44" mass="0.274801"/>
                    <geom name="actor/left_thumb1" size="0.011 0.0180931" pos="0.015 -0.021 -0.0084" quat="0.809169 -0.47813 -0.341521 0" type="capsule" conaffinity="44" mass="0.0139158"/>
                    <geom name="actor/left_index1" size="0.009 0.0319411" pos="0.064125 -0.016875 -0.002025" quat="0.717818 -0.177186 -0.673307 0" type="capsule" conaffinity="44" mass="0.0139006"/>
                    <geom name="actor/left_middle1" size="0.009 0.0308784" pos="0.064125 -0.000675 -0.000675" quat="0.710818 -0.00740354 -0.703337 0" type="capsule" conaffinity="44" mass="0.0135113"/>
                    <geom name="actor/left_ring1" size="0.0085 0.0297477" pos="0.060075 0.014175 -0.0027" quat="0.722392 0.158798 -0.673003 0" type="capsule" conaffinity="44" mass="0.0115733"/>
                    <geom name="actor/left_pinky1" size="0.008 0.0286388" pos="0.05265 0.027 -0.006075" quat="0.742339 0.305743 -0.5962 0" type="capsule" conaffinity="44" mass="0.00983423"/>
                    <body name="actor/left_index1" pos="0.095 -0.025 -0.003">
                      <joint name="actor/left_index1_0" range="-0.698132 0.698132" armature="0.002" limited="true"/>
                      <joint name="actor/left_index1_1" range="-0.523599 2.0944" armature="0.002" axis="0 1 0" limited="true"/>
                      <geom name="actor/left_index2" size="0.009 0.017066" pos="0.017 0 -0.0015" quat="0.737528 0 -0.675317 0" type="capsule" conaffinity="44" mass="0.00845077"/>
                      <body name="actor/left_index2" pos="0.034 0 -0.003">
                        <joint name="actor/left_index2_0" range="-0.523599 2.0944" armature="0.002" axis="0 1 0" limited="true"/>
                        <geom name="actor/left_index3" size="0.009 0.0115434" pos="0.0115 0 -0.001" quat="0.737099 0 -0.675785 0" type="capsule" conaffinity="44" mass="0.00642742"/>
                        <geom name="actor/left_index_tip" size="0.0081 0.00923472" pos="0.0322 0 -0.0028" quat="0.737099 0 -0.675785 0" type="capsule" conaffinity="44" mass="0.00434303"/>
                        <body name="actor/left_index3" pos="0.023 0 -0.002"/>
                      </body>
                    </body>
                    <body name="actor/left_middle1" pos="0.095 -0.001 -0.001">
                      <joint name="actor/left_middle1_0" range="-0.698132 0.698132" armature="0.002" limited="true"/>
                      <joint name="actor/left_middle1_1" range="-0.523599 2.0944" armature="0.002" axis="-0.0570498 0.998371 0" limited="true"/>
                      <geom name="actor/left_middle2" size="0.009 0.017557" pos="0.0175 0.001 -0.001" quat="0.726965 0.0391746 -0.685556 0" type="capsule" conaffinity="44" mass="0.00863066"/>
                      <body name="actor/left_middle2" pos="0.035 0.002 -0.002">
                        <joint name="actor/left_middle2_0" range="-0.523599 2.0944" armature="0.002" axis="-0.039968 0.999201 0" limited="true"/>
                        <geom name="actor/left_middle3" size="0.009 0.0125499" pos="0.0125 0.0005 -0.001" quat="0.734739 0.0271123 -0.677808 0" type="capsule" conaffinity="44" mass="0.00679618"/>
                        <geom name="actor/left_middle_tip" size="0.0081 0.0100399" pos="0.035 0.0014 -0.0028" quat="0.734739 0.0271123 -0.677808 0" type="capsule" conaffinity="44" mass="0.00458198"/>
                        <body name="actor/left_middle3" pos="0.025 0.001 -0.002"/>
                      </body>
                    </body>
                    <body name="actor/left_pinky1" pos="0.078 0.04 -0.009">
                      <joint name="actor/left_pinky1_0" range="-0.698132 0.698132" armature="0.002" limited="true"/>
                      <joint name="actor/left_pinky1_1" range="-0.523599 2.0944" armature="0.002" axis="-0.263117 0.964764 0" limited="true"/>
                      <geom name="actor/left_pinky2" size="0.008 0.0114455" pos="0.011 0.003 -0.001" quat="0.73735 0.177739 -0.651708 0" type="capsule" conaffinity="44" mass="0.00485714"/>
                      <body name="actor/left_pinky2" pos="0.022 0.006 -0.002">
                        <joint name="actor/left_pinky2_0" range="-0.523599 2.0944" armature="0.002" axis="-0.164399 0.986394 0" limited="true"/>
                        <geom name="actor/left_pinky3" size="0.008 0.00917878" pos="0.009 0.0015 -0.001" quat="0.74463 0.109733 -0.658396 0" type="capsule" conaffinity="44" mass="0.00420096"/>
                        <geom name="actor/left_pinky_tip" size="0.0072 0.00734302" pos="0.0252 0.0042 -0.0028" quat="0.74463 0.109733 -0.658396 0" type="capsule" conaffinity="44" mass="0.00284728"/>
                        <body name="actor/left_pinky3" pos="0.018 0.003 -0.002"/>
                      </body>
                    </body>
                    <body name="actor/left_ring1" pos="0.089 0.021 -0.004">
                      <joint name="actor/left_ring1_0" range="-0.698132 0.698132" armature="0.002" limited="true"/>
                      <joint name="actor/left_ring1_1" range="-0.523599 2.0944" armature="0.002" axis="-0.127971 0.991778 0" limited="true"/>
                      <geom name="actor/left_ring2" size="0.0085 0.0156605" pos="0.0155 0.002 -0.001" quat="0.729334 0.0875526 -0.678533 0" type="capsule" conaffinity="44" mass="0.00696961"/>
                      <body name="actor/left_ring2" pos="0.031 0.004 -0.002">
                        <joint name="actor/left_ring2_0" range="-0.523599 2.0944" armature="0.002" axis="-0.0866296 0.996241 0" limited="true"/>
                        <geom name="actor/left_ring3" size="0.0085 0.0115866" pos="0.0115 0.001 -0.001" quat="0.736989 0.0585533 -0.673363 0" type="capsule" conaffinity="44" mass="0.0056383"/>
                        <geom name="actor/left_ring_tip" size="0.00765 0.0092693" pos="0.0322 0.0028 -0.0028" quat="0.736989 0.0585533 -0.673363 0" type="capsule" conaffinity="44" mass="0.00380362"/>
                        <body name="actor/left_ring3" pos="0.023 0.002 -0.002"/>
                      </body>
                    </body>
                    <body name="actor/left_thumb1" pos="0.025 -0.035 -0.014">
                      <joint name="actor/left_thumb1_0" range="-1.74533 1.74533" armature="0.002" axis="1 0 0" limited="true"/>
                      <joint name="actor/left_thumb1_1" range="-1.74533 1.74533" armature="0.002" axis="0 1 0" limited="true"/>
                      <joint name="actor/left_thumb1_2" range="-1.74533 1.74533" armature="0.002" limited="true"/>
                      <geom name="actor/left_thumb2" size="0.011 0.0183712" pos="0.0125 -0.0125 -0.005" quat="0.797548 -0.426566 -0.426566 0" type="capsule" conaffinity="44" mass="0.014068"/>
                      <body name="actor/left_thumb2" pos="0.025 -0.025 -0.01">
                        <joint name="actor/left_thumb2_0" range="-1.74533 1.74533" armature="0.002" axis="0.672673 0.73994 0" limited="true"/>
                        <joint name="actor/left_thumb2_1" range="-1.74533 1.74533" armature="0.002" limited="true"/>
                        <geom name="actor/left_thumb3" size="0.011 0.0150748" pos="0.011 -0.01 -0.0025" quat="0.763492 -0.434424 -0.477866 0" type="capsule" conaffinity="44" mass="0.0122639"/>
                        <geom name="actor/left_thumb_tip" size="0.0099 0.0120599" pos="0.0308 -0.028 -0.007" quat="0.763492 -0.434424 -0.477866 0" type="capsule" conaffinity="44" mass="0.00827212"/>
                        <body name="actor/left_thumb3" pos="0.022 -0.02 -0.005"/>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
            <body name="actor/right_collar" pos="-0.083 0.011 0.119">
              <joint name="actor/right_collar_0" range="-1.0472 1.0472" armature="0.02" axis="0 1 0" limited="true"/>
              <joint name="actor/right_collar_1" range="-1.0472 1.0472" armature="0.02" axis="1 0 0" limited="true"/>
              <joint name="actor/right_collar_2" range="-1.0472 1.0472" armature="0.02" limited="true"/>
              <geom name="actor/right_shoulder" size="0.055 0.0613229" pos="-0.0565 0.004 0.0235" quat="0.55533 0.0587295 0.829554 0" type="capsule" conaffinity="44" mass="1.13228"/>
              <body name="actor/right_shoulder" pos="-0.113 0.008 0.047">
                <joint name="actor/right_shoulder_0" range="-3.10669 3.10669" armature="0.02" axis="0 1 0" limited="true"/>
                <joint name="actor/right_shoulder_1" range="-2.61799 2.61799" armature="0.02" axis="1 0 0" limited="true"/>
                <joint name="actor/right_shoulder_2" range="-3.10669 3.10669" armature="0.02" limited="true"/>
                <geom name="actor/right_elbow" size="0.045 0.131108" pos="-0.13 0.0155 -0.007" quat="0.725738 0.0814504 0.683133 0" type="capsule" conaffinity="44" mass="1.2462"/>
                <body name="actor/right_elbow" pos="-0.26 0.031 -0.014">
                  <joint name="actor/right_elbow_0" range="-2.96706 2.96706" armature="0.02" axis="0 1 0" limited="true"/>
                  <joint name="actor/right_elbow_1" range="-2.61799 2.61799" armature="0.02" axis="1 0 0" limited="true"/>
                  <joint name="actor/right_elbow_2" range="-2.96706 2.96706" armature="0.02" limited="true"/>
                  <geom name="actor/right_wrist" size="0.037 0.134579" pos="-0.1345 0.003 -0.0035" quat="0.716243 0.0155616 0.697678 0" type="capsule" conaffinity="44" mass="0.832756"/>
                  <body name="actor/right_wrist" pos="-0.269 0.006 -0.007">
                    <joint name="actor/right_wrist_0" range="-1.74533 1.74533" armature="0.02" axis="0 1 0" limited="true"/>
                    <joint name="actor/right_wrist_1" range="-1.74533 1.74533" armature="0.02" axis="1 0 0" limited="true"/>
                    <joint name="actor/right_wrist_2" range="-1.74533 1.74533" armature="0.02" limited="true"/>
                    <geom name="actor/right_palm" size="0.03 0.0475053" pos="-0.0475 -0.0005 -0.0005" quat="0.710818 -0.00740354 0.703337 0" type="capsule" conaffinity="44" mass="0.274801"/>
                    <geom name="actor/right_thumb1" size="0.011 0.0180931" pos="-0.015 -0.021 -0.0084" quat="0.809169 -0.47813 0.341521 0" type="capsule" conaffinity="44" mass="0.0139158"/>
                    <geom name="actor/right_index1" size="0.009 0.0319411" pos="-0.064125 -0.016875 -0.002025" quat="0.717818 -0.177186 0.673307 0" type="capsule" conaffinity="44" mass="0.0139006"/>
                    <geom name="actor/right_middle1" size="0.009 0.0308784" pos="-0.064125 -0.000675 -0.000675" quat="0.710818 -0.00740354 0.703337 0" type="capsule" conaffinity="44" mass="0.0135113"/>
                    <geom name="actor/right_ring1" size="0.0085 0.0297477" pos="-0.060075 0.014175 -0.0027" quat="0.722392 0.158798 0.673003 0" type="capsule" conaffinity="44" mass="0.0115733"/>
                    <geom name="actor/right_pinky1" size="0.008 0.0286388" pos="-0.05265 0.027 -0.006075" quat="0.742339 0.305743 0.5962 0" type="capsule" conaffinity="44" mass="0.00983423"/>
                    <body name="actor/right_index1" pos="-0.095 -0.025 -0.003">
                      <joint name="actor/right_index1_0" range="-0.698132 0.698132" armature="0.002" limited="true"/>
                      <joint name="actor/right_index1_1" range="-0.523599 2.0944" armature="0.002" axis="0 -1 0" limited="true"/>
                      <geom name="actor/right_index2" size="0.009 0.017066" pos="-0.017 0 -0.0015" quat="0.737528 0 0.675317 0" type="capsule" conaffinity="44" mass="0.00845077"/>
                      <body name="actor/right_index2" pos="-0.034 0 -0.003">
                        <joint name="actor/right_index2_0" range="-0.523599 2.0944" armature="0.002" axis="0 -1 0" limited="true"/>
                        <geom name="actor/right_index3" size="0.009 0.0115434" pos="-0.0115 0 -0.001" quat="0.737099 0 0.675785 0" type="capsule" conaffinity="44" mass="0.00642742"/>
                        <geom name="actor/right_index_tip" size="0.0081 0.00923472" pos="-0.0322 0 -0.0028" quat="0.737099 0 0.675785 0" type="capsule" conaffinity="44" mass="0.00434303"/>
                        <body name="actor/right_index3" pos="-0.023 0 -0.002"/>
                      </body>
                    </body>
                    <body name="actor/right_middle1" pos="-0.095 -0.001 -0.001">
                      <joint name="actor/right_middle1_0" range="-0.698132 0.698132" armature="0.002" limited="true"/>
                      <joint name="actor/right_middle1_1" range="-0.523599 2.0944" armature="0.002" axis="-0.0570498 -0.998371 0" limited="true"/>
                      <geom name="actor/right_middle2" size="0.009 0.017557" pos="-0.0175 0.001 -0.001" quat="0.726965 0.0391746 0.685556 0" type="capsule" conaffinity="44" mass="0.00863066"/>
                      <body name="actor/right_middle2" pos="-0.035 0.002 -0.002">
                        <joint name="actor/right_middle2_0" range="-0.523599 2.0944" armature="0.002" axis="-0.039968 -0.999201 0" limited="true"/>
                        <geom name="actor/right_middle3" size="0.009 0.0125499" pos="-0.0125 0.0005 -0.001" quat="0.734739 0.0271123 0.677808 0" type="capsule" conaffinity="44" mass="0.00679618"/>
                        <geom name="actor/right_middle_tip" size="0.0081 0.0100399" pos="-0.035 0.0014 -0.0028" quat="0.734739 0.0271123 0.677808 0" type="capsule" conaffinity="44" mass="0.00458198"/>
                        <body name="actor/right_middle3" pos="-0.025 0.001 -0.002"/>
                      </body>
                    </body>
                    <body name="actor/right_pinky1" pos="-0.078 0.04 -0.009">
                      <joint name="actor/right_pinky1_0" range="-0.698132 0.698132" armature="0.002" limited="true"/>
                      <joint name="actor/right_pinky1_1" range="-0.523599 2.0944" armature="0.002" axis="-0.263117 -0.964764 0" limited="true"/>
                      <geom name="actor/right_pinky2" size="0.008 0.0114455" pos="-0.011 0.003 -0.001" quat="0.73735 0.177739 0.651708 0" type="capsule" conaffinity="44" mass="0.00485714"/>
                      <body name="actor/right_pinky2" pos="-0.022 0.006 -0.002">
                        <joint name="actor/right_pinky2_0" range="-0.523599 2.0944" armature="0.002" axis="-0.164399 -0.986394 0" limited="true"/>
                        <geom name="actor/right_pinky3" size="0.008 0.00917878" pos="-0.009 0.0015 -0.001" quat="0.74463 0.109733 0.658396 0" type="capsule" conaffinity="44" mass="0.00420096"/>
                        <geom name="actor/right_pinky_tip" size="0.0072 0.00734302" pos="-0.0252 0.0042 -0.0028" quat="0.74463 0.109733 0.658396 0" type="capsule" conaffinity="44" mass="0.00284728"/>
                        <body name="actor/right_pinky3" pos="-0.018 0.003 -0.002"/>
                      </body>
                    </body>
                    <body name="actor/right_ring1" pos="-0.089 0.021 -0.004">
                      <joint name="actor/right_ring1_0" range="-0.698132 0.698132" armature="0.002" limited="true"/>
                      <joint name="actor/right_ring1_1" range="-0.523599 2.0944" armature="0.002" axis="-0.127971 -0.991778 0" limited="true"/>
                      <geom name="actor/right_ring2" size="0.0085 0.0156605" pos="-0.0155 0.002 -0.001" quat="0.729334 0.0875526 0.678533 0" type="capsule" conaffinity="44" mass="0.00696961"/>
                      <body name="actor/right_ring2" pos="-0.031 0.004 -0.002">
                        <joint name="actor/right_ring2_0" range="-0.523599 2.0944" armature="0.002" axis="-0.0866296 -0.996241 0" limited="true"/>
                        <geom name="actor/right_ring3" size="0.0085 0.0115866" pos="-0.0115 0.001 -0.001" quat="0.736989 0.0585533 0.673363 0" type="capsule" conaffinity="44" mass="0.0056383"/>
                        <geom name="actor/right_ring_tip" size="0.00765 0.0092693" pos="-0.0322 0.0028 -0.0028" quat="0.736989 0.0585533 0.673363 0" type="capsule" conaffinity="44" mass="0.00380362"/>
                        <body name="actor/right_ring3" pos="-0.023 0.002 -0.002"/>
                      </body>
                    </body>
                    <body name="actor/right_thumb1" pos="-0.025 -0.035 -0.014">
                      <joint name="actor/right_thumb1_0" range="-1.74533 1.74533" armature="0.002" axis="1 0 0" limited="true"/>
                      <joint name="actor/right_thumb1_1" range="-1.74533 1.74533" armature="0.002" axis="0 1 0" limited="true"/>
                      <joint name="actor/right_thumb1_2" range="-1.74533 1.74533" armature="0.002" limited="true"/>
                      <geom name="actor/right_thumb2" size="0.011 0.0183712" pos="-0.0125 -0.0125 -0.005" quat="0.797548 -0.426566 0.426566 0" type="capsule" conaffinity="44" mass="0.014068"/>
                      <body name="actor/right_thumb2" pos="-0.025 -0.025 -0.01">
                        <joint name="actor/right_thumb2_0" range="-1.74533 1.74533" armature="0.002" axis="0.672673 -0.73994 0" limited="true"/>
                        <joint name="actor/right_thumb2_1" range="-1.74533 1.74533" armature="0.002" limited="true"/>
                        <geom name="actor/right_thumb3" size="0.011 0.0150748" pos="-0.011 -0.01 -0.0025" quat="0.763492 -0.434424 0.477866 0" type="capsule" conaffinity="44" mass="0.0122639"/>
                        <geom name="actor/right_thumb_tip" size="0.0099 0.0120599" pos="-0.0308 -0.028 -0.007" quat="0.763492 -0.434424 0.477866 0" type="capsule" conaffinity="44" mass="0.00827212"/>
                        <body name="actor/right_thumb3" pos="-0.022 -0.02 -0.005"/>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <general name="actor/left_hip_0" joint="actor/left_hip_0" input="pos" biastype="affine" gainprm="837.499" biasprm="0 -837.499 -67"/>
    <general name="actor/left_hip_1" joint="actor/left_hip_1" input="pos" biastype="affine" gainprm="837.499" biasprm="0 -837.499 -67"/>
    <general name="actor/left_hip_2" joint="actor/left_hip_2" input="pos" biastype="affine" gainprm="837.499" biasprm="0 -837.499 -67"/>
    <general name="actor/right_hip_0" joint="actor/right_hip_0" input="pos" biastype="affine" gainprm="837.499" biasprm="0 -837.499 -67"/>
    <general name="actor/right_hip_1" joint="actor/right_hip_1" input="pos" biastype="affine" gainprm="837.499" biasprm="0 -837.499 -67"/>
    <general name="actor/right_hip_2" joint="actor/right_hip_2" input="pos" biastype="affine" gainprm="837.499" biasprm="0 -837.499 -67"/>
    <general name="actor/spine1_0" joint="actor/spine1_0" input="pos" biastype="affine" gainprm="837.499" biasprm="0 -837.499 -67"/>
    <general name="actor/spine1_1" joint="actor/spine1_1" input="pos" biastype="affine" gainprm="837.499" biasprm="0 -837.499 -67"/>
    <general name="actor/spine1_2" joint="actor/spine1_2" input="pos" biastype="affine" gainprm="837.499" biasprm="0 -837.499 -67"/>
    <general name="actor/left_knee_0" joint="actor/left_knee_0" input="pos" biastype="affine" gainprm="628.125" biasprm="0 -628.125 -50.25"/>
    <general name="actor/left_knee_1" joint="actor/left_knee_1" input="pos" biastype="affine" gainprm="628.125" biasprm="0 -628.125 -50.25"/>
    <general name="actor/left_knee_2" joint="actor/left_knee_2" input="pos" biastype="affine" gainprm="628.125" biasprm="0 -628.125 -50.25"/>
    <general name="actor/right_knee_0" joint="actor/right_knee_0" input="pos" biastype="affine" gainprm="628.125" biasprm="0 -628.125 -50.25"/>
    <general name="actor/right_knee_1" joint="actor/right_knee_1" input="pos" biastype="affine" gainprm="628.125" biasprm="0 -628.125 -50.25"/>
    <general name="actor/right_knee_2" joint="actor/right_knee_2" input="pos" biastype="affine" gainprm="628.125" biasprm="0 -628.125 -50.25"/>
    <general name="actor/spine2_0" joint="actor/spine2_0" input="pos" biastype="affine" gainprm="837.499" biasprm="0 -837.499 -67"/>
    <general name="actor/spine2_1" joint="actor/spine2_1" input="pos" biastype="affine" gainprm="837.499" biasprm="0 -837.499 -67"/>
    <general name="actor/spine2_2" joint="actor/spine2_2" input="pos" biastype="affine" gainprm="837.499" biasprm="0 -837.499 -67"/>
    <general name="actor/left_ankle_0" joint="actor/left_ankle_0" input="pos" biastype="affine" gainprm="418.75" biasprm="0 -418.75 -33.5"/>
    <general name="actor/left_ankle_1" joint="actor/left_ankle_1" input="pos" biastype="affine" gainprm="418.75" biasprm="0 -418.75 -33.5"/>
    <general name="actor/left_ankle_2" joint="actor/left_ankle_2" input="pos" biastype="affine" gainprm="418.75" biasprm="0 -418.75 -33.5"/>
    <general name="actor/right_ankle_0" joint="actor/right_ankle_0" input="pos" biastype="affine" gainprm="418.75" biasprm="0 -418.75 -33.5"/>
    <general name="actor/right_ankle_1" joint="actor/right_ankle_1" input="pos" biastype="affine" gainprm="418.75" biasprm="0 -418.75 -33.5"/>
    <general name="actor/right_ankle_2" joint="actor/right_ankle_2" input="pos" biastype="affine" gainprm="418.75" biasprm="0 -418.75 -33.5"/>
    <general name="actor/spine3_0" joint="actor/spine3_0" input="pos" biastype="affine" gainprm="837.499" biasprm="0 -837.499 -67"/>
    <general name="actor/spine3_1" joint="actor/spine3_1" input="pos" biastype="affine" gainprm="837.499" biasprm="0 -837.499 -67"/>
    <general name="actor/spine3_2" joint="actor/spine3_2" input="pos" biastype="affine" gainprm="837.499" biasprm="0 -837.499 -67"/>
    <general name="actor/neck_0" joint="actor/neck_0" input="pos" biastype="affine" gainprm="157.031" biasprm="0 -157.031 -12.5625"/>
    <general name="actor/neck_1" joint="actor/neck_1" input="pos" biastype="affine" gainprm="157.031" biasprm="0 -157.031 -12.5625"/>
    <general name="actor/neck_2" joint="actor/neck_2" input="pos" biastype="affine" gainprm="157.031" biasprm="0 -157.031 -12.5625"/>
    <general name="actor/left_collar_0" joint="actor/left_collar_0" input="pos" biastype="affine" gainprm="261.719" biasprm="0 -261.719 -20.9375"/>
    <general name="actor/left_collar_1" joint="actor/left_collar_1" input="pos" biastype="affine" gainprm="261.719" biasprm="0 -261.719 -20.9375"/>
    <general name="actor/left_collar_2" joint="actor/left_collar_2" input="pos" biastype="affine" gainprm="261.719" biasprm="0 -261.719 -20.9375"/>
    <general name="actor/right_collar_0" joint="actor/right_collar_0" input="pos" biastype="affine" gainprm="261.719" biasprm="0 -261.719 -20.9375"/>
    <general name="actor/right_collar_1" joint="actor/right_collar_1" input="pos" biastype="affine" gainprm="261.719" biasprm="0 -261.719 -20.9375"/>
    <general name="actor/right_collar_2" joint="actor/right_collar_2" input="pos" biastype="affine" gainprm="261.719" biasprm="0 -261.719 -20.9375"/>
    <general name="actor/left_shoulder_0" joint="actor/left_shoulder_0" input="pos" biastype="affine" gainprm="261.719" biasprm="0 -261.719 -20.9375"/>
    <general name="actor/left_shoulder_1" joint="actor/left_shoulder_1" input="pos" biastype="affine" gainprm="261.719" biasprm="0 -261.719 -20.9375"/>
    <general name="actor/left_shoulder_2" joint="actor/left_shoulder_2" input="pos" biastype="affine" gainprm="261.719" biasprm="0 -261.719 -20.9375"/>
    <general name="actor/right_shoulder_0" joint="actor/right_shoulder_0" input="pos" biastype="affine" gainprm="261.719" biasprm="0 -261.719 -20.9375"/>
    <general name="actor/right_shoulder_1" joint="actor/right_shoulder_1" input="pos" biastype="affine" gainprm="261.719" biasprm="0 -261.719 -20.9375"/>
    <general name="actor/right_shoulder_2" joint="actor/right_shoulder_2" input="pos" biastype="affine" gainprm="261.719" biasprm="0 -261.719 -20.9375"/>
    <general name="actor/left_elbow_0" joint="actor/left_elbow_0" input="pos" biastype="affine" gainprm="157.031" biasprm="0 -157.031 -12.5625"/>
    <general name="actor/left_elbow_1" joint="actor/left_elbow_1" input="pos" biastype="affine" gainprm="157.031" biasprm="0 -157.031 -12.5625"/>
    <general name="actor/left_elbow_2" joint="actor/left_elbow_2" input="pos" biastype="affine" gainprm="157.031" biasprm="0 -157.031 -12.5625"/>
    <general name="actor/right_elbow_0" joint="actor/right_elbow_0" input="pos" biastype="affine" gainprm="157.031" biasprm="0 -157.031 -12.5625"/>
    <general name="actor/right_elbow_1" joint="actor/right_elbow_1" input="pos" biastype="affine" gainprm="157.031" biasprm="0 -157.031 -12.5625"/>
    <general name="actor/right_elbow_2" joint="actor/right_elbow_2" input="pos" biastype="affine" gainprm="157.031" biasprm="0 -157.031 -12.5625"/>
    <general name="actor/left_wrist_0" joint="actor/left_wrist_0" input="pos" biastype="affine" gainprm="41.875" biasprm="0 -41.875 -3.35"/>
    <general name="actor/left_wrist_1" joint="actor/left_wrist_1" input="pos" biastype="affine" gainprm="41.875" biasprm="0 -41.875 -3.35"/>
    <general name="actor/left_wrist_2" joint="actor/left_wrist_2" input="pos" biastype="affine" gainprm="41.875" biasprm="0 -41.875 -3.35"/>
    <general name="actor/right_wrist_0" joint="actor/right_wrist_0" input="pos" biastype="affine" gainprm="41.875" biasprm="0 -41.875 -3.35"/>
    <general name="actor/right_wrist_1" joint="actor/right_wrist_1" input="pos" biastype="affine" gainprm="41.875" biasprm="0 -41.875 -3.35"/>
    <general name="actor/right_wrist_2" joint="actor/right_wrist_2" input="pos" biastype="affine" gainprm="41.875" biasprm="0 -41.875 -3.35"/>
    <general name="actor/left_index1_0" joint="actor/left_index1_0" input="pos" biastype="affine" gainprm="2.09375" biasprm="0 -2.09375 -0.1675"/>
    <general name="actor/left_index1_1" joint="actor/left_index1_1" input="pos" biastype="affine" gainprm="2.09375" biasprm="0 -2.09375 -0.1675"/>
    <general name="actor/left_index2_0" joint="actor/left_index2_0" input="pos" biastype="affine" gainprm="2.09375" biasprm="0 -2.09375 -0.1675"/>
    <general name="actor/left_middle1_0" joint="actor/left_middle1_0" input="pos" biastype="affine" gainprm="2.09375" biasprm="0 -2.09375 -0.1675"/>
    <general name="actor/left_middle1_1" joint="actor/left_middle1_1" input="pos" biastype="affine" gainprm="2.09375" biasprm="0 -2.09375 -0.1675"/>
    <general name="actor/left_middle2_0" joint="actor/left_middle2_0" input="pos" biastype="affine" gainprm="2.09375" biasprm="0 -2.09375 -0.1675"/>
    <general name="actor/left_pinky1_0" joint="actor/left_pinky1_0" input="pos" biastype="affine" gainprm="2.09375" biasprm="0 -2.09375 -0.1675"/>
    <general name="actor/left_pinky1_1" joint="actor/left_pinky1_1" input="pos" biastype="affine" gainprm="2.09375" biasprm="0 -2.09375 -0.1675"/>
    <general name="actor/left_pinky2_0" joint="actor/left_pinky2_0" input="pos" biastype="affine" gainprm="2.09375" biasprm="0 -2.09375 -0.1675"/>
    <general name="actor/left_ring1_0" joint="actor/left_ring1_0" input="pos" biastype="affine" gainprm="2.09375" biasprm="0 -2.09375 -0.1675"/>
    <general name="actor/left_ring1_1" joint="actor/left_ring1_1" input="pos" biastype="affine" gainprm="2.09375" biasprm="0 -2.09375 -0.1675"/>
    <general name="actor/left_ring2_0" joint="actor/left_ring2_0" input="pos" biastype="affine" gainprm="2.09375" biasprm="0 -2.09375 -0.1675"/>
    <general name="actor/left_thumb1_0" joint="actor/left_thumb1_0" input="pos" biastype="affine" gainprm="3.14062" biasprm="0 -3.14062 -0.25125"/>
    <general name="actor/left_thumb1_1" joint="actor/left_thumb1_1" input="pos" biastype="affine" gainprm="3.14062" biasprm="0 -3.14062 -0.25125"/>
    <general name="actor/left_thumb1_2" joint="actor/left_thumb1_2" input="pos" biastype="affine" gainprm="3.14062" biasprm="0 -3.14062 -0.25125"/>
    <general name="actor/left_thumb2_0" joint="actor/left_thumb2_0" input="pos" biastype="affine" gainprm="3.14062" biasprm="0 -3.14062 -0.25125"/>
    <general name="actor/left_thumb2_1" joint="actor/left_thumb2_1" input="pos" biastype="affine" gainprm="3.14062" biasprm="0 -3.14062 -0.25125"/>
    <general name="actor/right_index1_0" joint="actor/right_index1_0" input="pos" biastype="affine" gainprm="2.09375" biasprm="0 -2.09375 -0.1675"/>
    <general name="actor/right_index1_1" joint="actor/right_index1_1" input="pos" biastype="affine" gainprm="2.09375" biasprm="0 -2.09375 -0.1675"/>
    <general name="actor/right_index2_0" joint="actor/right_index2_0" input="pos" biastype="affine" gainprm="2.09375" biasprm="0 -2.09375 -0.1675"/>
    <general name="actor/right_middle1_0" joint="actor/right_middle1_0" input="pos" biastype="affine" gainprm="2.09375" biasprm="0 -2.09375 -0.1675"/>
    <general name="actor/right_middle1_1" joint="actor/right_middle1_1" input="pos" biastype="affine" gainprm="2.09375" biasprm="0 -2.09375 -0.1675"/>
    <general name="actor/right_middle2_0" joint="actor/right_middle2_0" input="pos" biastype="affine" gainprm="2.09375" biasprm="0 -2.09375 -0.1675"/>
    <general name="actor/right_pinky1_0" joint="actor/right_pinky1_0" input="pos" biastype="affine" gainprm="2.09375" biasprm="0 -2.09375 -0.1675"/>
    <general name="actor/right_pinky1_1" joint="actor/right_pinky1_1" input="pos" biastype="affine" gainprm="2.09375" biasprm="0 -2.09375 -0.1675"/>
    <general name="actor/right_pinky2_0" joint="actor/right_pinky2_0" input="pos" biastype="affine" gainprm="2.09375" biasprm="0 -2.09375 -0.1675"/>
    <general name="actor/right_ring1_0" joint="actor/right_ring1_0" input="pos" biastype="affine" gainprm="2.09375" biasprm="0 -2.09375 -0.1675"/>
    <general name="actor/right_ring1_1" joint="actor/right_ring1_1" input="pos" biastype="affine" gainprm="2.09375" biasprm="0 -2.09375 -0.1675"/>
    <general name="actor/right_ring2_0" joint="actor/right_ring2_0" input="pos" biastype="affine" gainprm="2.09375" biasprm="0 -2.09375 -0.1675"/>
    <general name="actor/right_thumb1_0" joint="actor/right_thumb1_0" input="pos" biastype="affine" gainprm="3.14062" biasprm="0 -3.14062 -0.25125"/>
    <general name="actor/right_thumb1_1" joint="actor/right_thumb1_1" input="pos" biastype="affine" gainprm="3.14062" biasprm="0 -3.14062 -0.25125"/>
    <general name="actor/right_thumb1_2" joint="actor/right_thumb1_2" input="pos" biastype="affine" gainprm="3.14062" biasprm="0 -3.14062 -0.25125"/>
    <general name="actor/right_thumb2_0" joint="actor/right_thumb2_0" input="pos" biastype="affine" gainprm="3.14062" biasprm="0 -3.14062 -0.25125"/>
    <general name="actor/right_thumb2_1" joint="actor/right_thumb2_1" input="pos" biastype="affine" gainprm="3.14062" biasprm="0 -3.14062 -0.25125"/>
  </actuator>
</mujoco>
