MODULE EgmJointSession
    ! A joint EGM session for egm_driver_node (ROS 2 package irb_driver): the robot follows the joint position
    ! and speed references the driver sends over UDP, 250 Hz. NOT TESTED on a controller here (no hardware):
    ! read docs/egm_driver.md first, run it in manual reduced speed, and keep a hand on the enabling device.
    !
    ! Set-up (once, System Parameters):
    !   Communication > Transmission Protocol: a UDPUC device "EGM_PC", Remote Address = the PC's IP address,
    !     Remote Port Number = 6511 (egm_driver_node's `port`), Local Port Number = 0 (any).
    !   Motion > External Motion Interface Data: the configuration "default" (Level: Filtering; Do Not Restart
    !     After Motors Off: on; Return to Programmed Position when Stopped: off).
    !
    ! What the settings do:
    !   \CommTimeout:=1      no EgmSensor for 1 s ends the session with ERR_UDPUC_COMM (41822); the driver
    !                        answers every message, holds at zero speed when its reference is stale, and stops
    !                        answering at shutdown, so this timeout is what ends a session after the PC leaves.
    !   \SampleRate:=4       ms between EgmRobot messages (a multiple of 4; 4 = 250 Hz, the driver's nominal cycle).
    !   \MaxSpeedDeviation   the largest speed change the robot accepts per second (deg/s); the driver limits its
    !                        own speed steps (speed_step), this is the controller's second line.
    !   \MaxPosDeviation     the largest distance (deg) between the reference and the actual position before the
    !                        controller stops with an error.
    !   convergence (J1..J6) the session ends when every joint stays within this band of the reference for
    !                        \CondTime s; a very long CondTime keeps it running until the program stops it.
    !   \PosCorrGain:=1      position guidance with the speed reference fed forward (0 = speed control only:
    !                        the robot then keeps moving at the last speed until CommTimeout if the PC stops).
    !   \RampInTime:=0.05    s over which EGM takes over from the programmed motion.

    VAR egmident egm_id;
    CONST egm_minmax convergence := [-0.1, 0.1];  ! deg
    ! Where the session starts: the driver's first reference is this pose (it sends the feedback first).
    PERS jointtarget start_pose := [[0, 0, 0, 0, 30, 0], [9E9, 9E9, 9E9, 9E9, 9E9, 9E9]];

    PROC main()
        MoveAbsJ start_pose, v100, fine, tool0;
        EGMReset egm_id;
        EGMGetId egm_id;
        EGMSetupUC ROB_1, egm_id, "default", "EGM_PC" \Joint \CommTimeout:=1;
        EGMActJoint egm_id \Tool:=tool0 \J1:=convergence \J2:=convergence \J3:=convergence
            \J4:=convergence \J5:=convergence \J6:=convergence \SampleRate:=4 \MaxPosDeviation:=10
            \MaxSpeedDeviation:=100;
        EGMRunJoint egm_id, EGM_STOP_HOLD \J1 \J2 \J3 \J4 \J5 \J6 \CondTime:=1000000 \RampInTime:=0.05
            \PosCorrGain:=1;
        EGMReset egm_id;
    ERROR
        IF ERRNO = ERR_UDPUC_COMM THEN
            TPWrite "EGM: no answer from egm_driver_node for CommTimeout; session ended";
            EGMReset egm_id;
            RETURN;
        ENDIF
    ENDPROC
ENDMODULE
