<!-- A Lanczos sinc filter (3 lobes: radius 3 px, alternating lobes): black and white stripes seen directly and through a glass sphere, a hot spot from a point light close to the wall, and the film's edges. -->
<scene version="3.0.0">
    <default name="spp" value="16"/>
    <default name="width" value="480"/>
    <default name="height" value="320"/>
    <default name="max_depth" value="5"/>

    <integrator type="whitted">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="50"/>
        <transform name="to_world">
            <lookat origin="0.3, 0.4, 4" target="0, 0.1, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="stratified">
            <integer name="sample_count" value="$spp"/>
            <boolean name="jitter" value="false"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$width"/>
            <integer name="height" value="$height"/>
            <rfilter type="lanczos"/>
        </film>
    </sensor>
    <bsdf type="diffuse" id="white"><rgb name="reflectance" value="0.9, 0.9, 0.88"/></bsdf>
    <bsdf type="diffuse" id="black"><rgb name="reflectance" value="0.02, 0.02, 0.03"/></bsdf>
    <bsdf type="diffuse" id="floor_grey"><rgb name="reflectance" value="0.5, 0.5, 0.5"/></bsdf>
    <shape type="rectangle" id="stripe0">
        <transform name="to_world"><matrix value="0.3 0 0 -2.7   0 1.6 0 0.6   0 0 1 -2   0 0 0 1"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle" id="stripe1">
        <transform name="to_world"><matrix value="0.3 0 0 -2.1   0 1.6 0 0.6   0 0 1 -2   0 0 0 1"/></transform>
        <ref id="black"/>
    </shape>
    <shape type="rectangle" id="stripe2">
        <transform name="to_world"><matrix value="0.3 0 0 -1.5   0 1.6 0 0.6   0 0 1 -2   0 0 0 1"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle" id="stripe3">
        <transform name="to_world"><matrix value="0.3 0 0 -0.9   0 1.6 0 0.6   0 0 1 -2   0 0 0 1"/></transform>
        <ref id="black"/>
    </shape>
    <shape type="rectangle" id="stripe4">
        <transform name="to_world"><matrix value="0.3 0 0 -0.3   0 1.6 0 0.6   0 0 1 -2   0 0 0 1"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle" id="stripe5">
        <transform name="to_world"><matrix value="0.3 0 0 0.3   0 1.6 0 0.6   0 0 1 -2   0 0 0 1"/></transform>
        <ref id="black"/>
    </shape>
    <shape type="rectangle" id="stripe6">
        <transform name="to_world"><matrix value="0.3 0 0 0.9   0 1.6 0 0.6   0 0 1 -2   0 0 0 1"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle" id="stripe7">
        <transform name="to_world"><matrix value="0.3 0 0 1.5   0 1.6 0 0.6   0 0 1 -2   0 0 0 1"/></transform>
        <ref id="black"/>
    </shape>
    <shape type="rectangle" id="stripe8">
        <transform name="to_world"><matrix value="0.3 0 0 2.1   0 1.6 0 0.6   0 0 1 -2   0 0 0 1"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle" id="stripe9">
        <transform name="to_world"><matrix value="0.3 0 0 2.7   0 1.6 0 0.6   0 0 1 -2   0 0 0 1"/></transform>
        <ref id="black"/>
    </shape>
    <shape type="rectangle" id="floor">   <!-- y = -1, normal +y -->
        <transform name="to_world"><matrix value="4 0 0 0   0 0 1 -1   0 -4 0 -0.5   0 0 0 1"/></transform>
        <ref id="floor_grey"/>
    </shape>
    <shape type="sphere" id="glass_sphere">
        <point name="center" x="-0.3" y="-0.2" z="0.4"/>
        <float name="radius" value="0.7"/>
        <bsdf type="dielectric"><float name="int_ior" value="1.5"/><float name="ext_ior" value="1.0"/></bsdf>
    </shape>
    <emitter type="point">   <!-- 0.25 from the wall: a bright, sharp hot spot -->
        <point name="position" x="0.95" y="0.3" z="-1.75"/>
        <rgb name="intensity" value="3, 3, 3"/>
    </emitter>
    <emitter type="point">
        <point name="position" x="-1.5" y="2.5" z="3"/>
        <rgb name="intensity" value="20, 20, 20"/>
    </emitter>
</scene>
