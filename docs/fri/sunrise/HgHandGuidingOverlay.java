package application;

import java.util.concurrent.TimeUnit;
import java.util.concurrent.TimeoutException;

import javax.inject.Inject;

import com.kuka.connectivity.fastRobotInterface.ClientCommandMode;
import com.kuka.connectivity.fastRobotInterface.FRIConfiguration;
import com.kuka.connectivity.fastRobotInterface.FRIJointOverlay;
import com.kuka.connectivity.fastRobotInterface.FRISession;
import com.kuka.roboticsAPI.applicationModel.RoboticsAPIApplication;
import com.kuka.roboticsAPI.deviceModel.LBR;
import com.kuka.roboticsAPI.motionModel.PositionHold;
import com.kuka.roboticsAPI.motionModel.controlModeModel.PositionControlMode;

/**
 * The robot side of `hg guide --robot iiwa` (docs/fri.md, "The Sunrise application").
 *
 * Opens an FRI session towards the PC that runs hgcli, waits until the connection quality is
 * good enough, then holds the current position in position control with a joint overlay in
 * client command mode POSITION: hgcli sends absolute joint targets every command period.
 * The overlay ends when hgcli stops answering (the controller rates the connection below GOOD),
 * when the hold's duration is over, or when the application is stopped on the smartPAD.
 *
 * Edit the four constants, add the class to a Sunrise project (Sunrise Workbench), install
 * the project on the cabinet and start the application on the smartPAD.
 */
public class HgHandGuidingOverlay extends RoboticsAPIApplication {

    /** The PC running hgcli, as the cabinet sees it (KONI or X66 network, docs/fri.md). */
    private static final String CLIENT_IP = "172.31.1.148";

    /** Send period [ms]: hgcli's --rate must be 1000 / (SEND_PERIOD_MS * RECEIVE_MULTIPLIER). */
    private static final int SEND_PERIOD_MS = 5;

    /** hgcli answers every RECEIVE_MULTIPLIER-th message. */
    private static final int RECEIVE_MULTIPLIER = 1;

    /** How long one hand-guiding session may last. */
    private static final int HOLD_MINUTES = 30;

    /** How long to wait for hgcli to answer before giving up. */
    private static final int CONNECT_TIMEOUT_S = 60;

    @Inject
    private LBR robot;

    @Override
    public void run() {
        FRIConfiguration friConfiguration =
                FRIConfiguration.createRemoteConfiguration(robot, CLIENT_IP);
        friConfiguration.setSendPeriodMilliSec(SEND_PERIOD_MS);
        friConfiguration.setReceiveMultiplier(RECEIVE_MULTIPLIER);
        // UDP 30200 on both sides is the default; hgcli's client_port / controller_port
        // options must match if these are changed:
        // friConfiguration.setPortOnRemote(30200);
        // friConfiguration.setPortOnController(30200);

        getLogger().info("FRI session to " + CLIENT_IP + ", send period " + SEND_PERIOD_MS
                + " ms, receive multiplier " + RECEIVE_MULTIPLIER);
        FRISession session = new FRISession(friConfiguration);
        try {
            session.await(CONNECT_TIMEOUT_S, TimeUnit.SECONDS);
        } catch (TimeoutException e) {
            getLogger().error("hgcli did not answer within " + CONNECT_TIMEOUT_S + " s: "
                    + "is `hg guide --robot iiwa` running on " + CLIENT_IP + "?");
            session.close();
            return;
        }
        getLogger().info("FRI connection quality: " + session.getFRIChannelInformation().getQuality());

        FRIJointOverlay overlay = new FRIJointOverlay(session, ClientCommandMode.POSITION);
        PositionHold hold = new PositionHold(new PositionControlMode(), HOLD_MINUTES,
                TimeUnit.MINUTES);
        try {
            robot.move(hold.addMotionOverlay(overlay));
        } catch (Exception e) {
            // The overlay ends with an error when hgcli stops answering: expected at the end of
            // every hand-guiding run.
            getLogger().info("overlay ended: " + e.getMessage());
        } finally {
            session.close();
        }
    }
}
