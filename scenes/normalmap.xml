<!-- Normal maps (a raw 8-bit PNG of tilted normals): a diffuse floor and cylinder, a mirror wall, a gold and a glass sphere, a plastic disk, a twosided sheet seen from behind, a cube (mesh uv), a tetrahedron (no uv: barycentric dp/du) and a uv blob with computed normals, each shaded about the perturbed normal. -->
<scene version="3.0.0">
    <default name="spp" value="4"/>
    <default name="width" value="240"/>
    <default name="height" value="160"/>
    <default name="max_depth" value="4"/>

    <integrator type="whitted">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="50"/>
        <transform name="to_world">
            <lookat origin="0.3, 1.7, 4.4" target="0, 0.55, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="stratified">
            <integer name="sample_count" value="$spp"/>
            <boolean name="jitter" value="false"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$width"/>
            <integer name="height" value="$height"/>
            <rfilter type="box"/>
        </film>
    </sensor>
    <emitter type="point">
        <point name="position" x="1.6" y="3" z="2.2"/>
        <rgb name="intensity" value="14, 13, 12"/>
    </emitter>
    <emitter type="point">
        <point name="position" x="-2.2" y="1.5" z="1"/>
        <rgb name="intensity" value="4, 5, 7"/>
    </emitter>
    <emitter type="constant">
        <rgb name="radiance" value="0.15, 0.18, 0.22"/>
    </emitter>

    <texture type="bitmap" id="bumps">
        <string name="filename" value="textures/bumps.png"/>
        <boolean name="raw" value="true"/>
    </texture>

    <shape type="rectangle" id="floor">
        <transform name="to_world"><scale value="3"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="normalmap">
            <texture type="bitmap" name="normalmap">
                <string name="filename" value="textures/bumps.png"/>
                <boolean name="raw" value="true"/>
                <transform name="to_uv"><scale x="3" y="2"/></transform>
            </texture>
            <bsdf type="diffuse"><rgb name="reflectance" value="0.6, 0.55, 0.5"/></bsdf>
        </bsdf>
    </shape>
    <shape type="rectangle" id="mirror-wall">
        <transform name="to_world"><scale x="2.2" y="1.2"/><rotate y="1" angle="20"/><translate x="-0.2" y="1.2" z="-1.6"/></transform>
        <bsdf type="normalmap">
            <ref name="normalmap" id="bumps"/>
            <bsdf type="conductor"/>
        </bsdf>
    </shape>
    <shape type="sphere" id="gold-sphere">
        <point name="center" x="-0.8" y="0.5" z="0"/>
        <float name="radius" value="0.5"/>
        <bsdf type="normalmap">
            <ref name="normalmap" id="bumps"/>
            <bsdf type="conductor"><string name="material" value="Au"/></bsdf>
        </bsdf>
    </shape>
    <shape type="sphere" id="glass-sphere">
        <transform name="to_world">
            <scale value="0.4"/><rotate x="0.6" y="0.8" angle="70"/><translate x="0.5" y="0.4" z="0.6"/>
        </transform>
        <bsdf type="normalmap">
            <ref name="normalmap" id="bumps"/>
            <bsdf type="dielectric"/>
        </bsdf>
    </shape>
    <shape type="cylinder" id="cylinder">
        <point name="p0" x="1.3" y="0" z="-0.4"/>
        <point name="p1" x="1.3" y="1.1" z="-0.4"/>
        <float name="radius" value="0.3"/>
        <bsdf type="normalmap">
            <ref name="normalmap" id="bumps"/>
            <bsdf type="diffuse"><rgb name="reflectance" value="0.2, 0.5, 0.3"/></bsdf>
        </bsdf>
    </shape>
    <shape type="disk" id="plastic-disk">
        <transform name="to_world"><scale value="0.45"/><rotate x="1" angle="-60"/><translate x="-1.7" y="0.6" z="-0.6"/></transform>
        <bsdf type="normalmap">
            <ref name="normalmap" id="bumps"/>
            <bsdf type="plastic"><rgb name="diffuse_reflectance" value="0.7, 0.3, 0.2"/></bsdf>
        </bsdf>
    </shape>
    <shape type="rectangle" id="sheet-from-behind">
        <transform name="to_world"><scale x="0.35" y="0.5"/><rotate y="1" angle="160"/><translate x="1.75" y="0.6" z="0.9"/></transform>
        <bsdf type="twosided">
            <bsdf type="normalmap">
                <ref name="normalmap" id="bumps"/>
                <bsdf type="diffuse"><rgb name="reflectance" value="0.3, 0.4, 0.8"/></bsdf>
            </bsdf>
        </bsdf>
    </shape>
    <shape type="cube" id="cube">
        <transform name="to_world"><scale value="0.22"/><rotate y="1" angle="30"/><translate x="-0.15" y="0.222" z="1.2"/></transform>
        <bsdf type="normalmap">
            <ref name="normalmap" id="bumps"/>
            <bsdf type="diffuse"><rgb name="reflectance" value="0.8, 0.8, 0.3"/></bsdf>
        </bsdf>
    </shape>
    <shape type="obj" id="tetrahedron">
        <string name="filename" value="meshes/tetrahedron.obj"/>
        <boolean name="face_normals" value="true"/>
        <transform name="to_world"><translate x="-2" y="10.04" z="23.75"/><scale value="0.05"/><rotate y="1" angle="25"/><translate x="0.75" z="1.05"/></transform>
        <bsdf type="normalmap">
            <ref name="normalmap" id="bumps"/>
            <bsdf type="diffuse"><rgb name="reflectance" value="0.9, 0.5, 0.6"/></bsdf>
        </bsdf>
    </shape>
    <shape type="ply" id="uv-blob">
        <string name="filename" value="meshes/blob.ply"/>
        <transform name="to_world"><scale value="0.25"/><translate x="-1.2" y="0.25" z="1.2"/></transform>
        <bsdf type="normalmap">
            <ref name="normalmap" id="bumps"/>
            <bsdf type="diffuse"><rgb name="reflectance" value="0.5, 0.8, 0.9"/></bsdf>
        </bsdf>
    </shape>
</scene>
