MODULE TorqueLog
    ! A background (semistatic) task logging the motor torque of the six axes at the EGM rate, for
    ! identification: `irb-bag merge-torque` (or docs/egm_driver.md's workflow) aligns this file with the joint
    ! log the PC records from egm_driver_node. NOT TESTED on a controller here (no hardware); irb-fake-egm writes
    ! the same CSV format so the workflow runs without one.
    !
    ! Set-up: Controller > Task: a task "TORQUE_LOG", Type SEMISTATIC (starts with the controller), this module.
    ! TestSignDefine channel, signal, unit, axis, sample time: signal 4002 is the motor torque of the axis on the
    ! arm side [N m] (4000 position [deg], 4001 speed [deg/s], 4003 external torque [N m]); channel k = axis k.
    ! The file goes to HOME: (fetch it over FTP or Robot Web Services after the run). Time is the task's clock in
    ! s since the log started: the PC aligns it with its own by cross-correlation, so no clock sync is needed.

    VAR iodev log;
    VAR clock timer;
    VAR num t;

    PROC main()
        FOR axis FROM 1 TO 6 DO
            TestSignDefine axis, 4002, ROB_1, axis, 0.004;
        ENDFOR
        Open "HOME:" \File:="torque.csv", log \Write;
        Write log, "time,joint,torque";
        ClkReset timer;
        ClkStart timer;
        WHILE TRUE DO
            t := ClkRead(timer \HighRes);
            FOR axis FROM 1 TO 6 DO
                Write log, NumToStr(t, 4) + ",joint_" + NumToStr(axis, 0) + "," + NumToStr(TestSignRead(axis), 4);
            ENDFOR
            WaitTime 0.004;
        ENDWHILE
    ERROR
        Close log;
    ENDPROC
ENDMODULE
