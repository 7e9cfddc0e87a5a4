// Times Weka's XMeans build inside one JVM (Weka 3.6 prints no build time of its own):
//   java -cp weka.jar:DIR WekaXMeansTimer FILE.arff REPEATS [XMeans options ...]
// prints one line per build: "seconds clusters", the first build a warm-up of the JIT.
// Used by benchmarks/bench_xmeans_weka.py, which compiles it with javac into a temp dir.
import java.io.BufferedReader;
import java.io.FileReader;
import java.util.Arrays;
import weka.clusterers.XMeans;
import weka.core.Instances;

public class WekaXMeansTimer {
  public static void main(String[] args) throws Exception {
    Instances data = new Instances(new BufferedReader(new FileReader(args[0])));
    int repeats = Integer.parseInt(args[1]);
    String[] options = Arrays.copyOfRange(args, 2, args.length);
    for (int i = 0; i <= repeats; i++) {
      XMeans xm = new XMeans();
      xm.setOptions(options.clone());
      long t0 = System.nanoTime();
      xm.buildClusterer(data);
      double s = (System.nanoTime() - t0) * 1e-9;
      System.out.println(s + " " + xm.numberOfClusters());
    }
  }
}
